# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""One DEM run of a tray's deck in Yade: ``yade -n -x yade_deck.py CASE.json RESULT.json``.

Runs inside Yade's own Python (Debian package ``yade``), not the package's: it reads a case
that ``benchmarks/dem/cases.py`` wrote from the twin's model and writes what it measured.

The set-up (docs/material.md, "Checked against DEM"):

- a periodic cell along the deck (x) and across it (y), so a short patch of deck stands for
  its whole length and width; gravity tilted by the deck angle;
- the deck, tiled from boxes (plain deck), square bars along x with gaps across (``slot``:
  a rod screen), or a facet plate with round holes in a square pattern (``round``), moved as one
  body set by a TranslationEngine whose velocity is the tray's computed velocity (the linkage's
  real motion, sampled over one crank turn, interpolated at each step's midpoint);
- spheres of the case's classes (one size each), placed at random without overlap (each
  against every placed sphere, periodic images included), rotation blocked: bulk material
  mostly slides and does not roll (the model's assumption too);
- the contact: Yade's viscoelastic law (ViscElMat: the case's friction and restitution, rotation
  blocked), or with ``"contact": "mindlin"`` the Hertz-Mindlin law (Yade's
  ``Law2_ScGeom_MindlinPhys_Mindlin``) with a viscous normal restitution, rotation free and an
  elastic-plastic rolling resistance: a rolling spring ``krot`` capped at
  ``material.rolling_friction`` * R * F_n (EDEM's type C; ``eta`` in Yade). ViscElMat's own
  rolling torque (``mR``) is broken in Yade 2023.02a (docs/material.md) and is not used.

Measured: the conveying speed (mean x velocity of the spheres on the deck, in blocks), the
bed depth (twice the mean height of the sphere centres above the deck), the largest sphere
speed seen (a sanity check), and for a screen each passage: class, time and distance travelled
along the deck since the screen opened. A sphere has passed when its centre is a radius below
the screen's underside, in the deck's frame (the deck itself moves by its amplitude). Screening
cases start on a closed deck (a gate plate over the screen) that is removed once the bed has
formed.
"""

import json
import math
import random
import sys
import time

import numpy as np
from yade import O, utils
from yade.wrapper import (Bo1_Box_Aabb, Bo1_Facet_Aabb, Bo1_Sphere_Aabb, ForceResetter,
                          Ig2_Box_Sphere_ScGeom, Ig2_Facet_Sphere_ScGeom,
                          Ig2_Sphere_Sphere_ScGeom, InsertionSortCollider, InteractionLoop,
                          Ip2_ViscElMat_ViscElMat_ViscElPhys, Law2_ScGeom_ViscElPhys_Basic,
                          NewtonIntegrator, PyRunner, TranslationEngine, ViscElMat)
from yade.wrapper import (FrictMat, Ig2_Box_Sphere_ScGeom6D, Ig2_Facet_Sphere_ScGeom6D,
                          Ig2_Sphere_Sphere_ScGeom6D, Ip2_FrictMat_FrictMat_MindlinPhys,
                          Law2_ScGeom_MindlinPhys_Mindlin, MatchMaker)

CASE, RESULT = sys.argv[1], sys.argv[2]
with open(CASE, encoding='utf-8') as case_file:
    case = json.load(case_file)
random.seed(case['seed'])

deck, particles, material = case['deck'], case['particles'], case['material']
frequency = case['frequency_hz']
period = 1.0 / frequency
velocity_table = np.asarray(case['deck_velocity'], dtype=float)   # (M, 2): x, z [m/s]
samples = len(velocity_table)
length, width = deck['cell_length'], deck['cell_width']
cell_height = 0.5
O.periodic = True
O.cell.setBox(length, width, cell_height)
deck_angle = deck.get('angle', 0.0)
gravity = 9.80665 * np.array([-math.sin(deck_angle), 0.0, -math.cos(deck_angle)])

friction_angle = math.atan(material['friction'])
contact = case.get('contact', 'viscel')
if contact == 'viscel':
    # et 1: an undamped tangential spring (the check's contact); a case may damp it
    tangential_restitution = material.get('tangential_restitution', 1.0)
    sphere_material = O.materials.append(ViscElMat(
        en=material['restitution'], et=tangential_restitution, young=material['young'],
        poisson=0.3, density=material['density'], frictionAngle=friction_angle))
    deck_material = O.materials.append(ViscElMat(
        en=material['restitution'], et=tangential_restitution, young=material['young'],
        poisson=0.3, density=7800.0, frictionAngle=friction_angle))
elif contact == 'mindlin':
    sphere_material = O.materials.append(FrictMat(
        young=material['young'], poisson=0.3, density=material['density'],
        frictionAngle=friction_angle))
    deck_material = O.materials.append(FrictMat(
        young=material['young'], poisson=0.3, density=7800.0, frictionAngle=friction_angle))
else:
    raise SystemExit(f'unknown contact {contact!r}')
rolling_friction = material.get('rolling_friction', 0.0)
blocked = case.get('blocked_rotation', contact == 'viscel')


def contact_functors():
    """Return the interaction loop's geometry, physics and law functors for the contact."""
    if contact == 'viscel':
        return ([Ig2_Sphere_Sphere_ScGeom(), Ig2_Box_Sphere_ScGeom(), Ig2_Facet_Sphere_ScGeom()],
                [Ip2_ViscElMat_ViscElMat_ViscElPhys()], [Law2_ScGeom_ViscElPhys_Basic()])
    # the rolling spring: stiff enough that the plastic cap, not the spring, sets the torque
    # (a rolling stiffness of about k_n r^2, k_n ~ E r, as EDEM's type C takes it), and soft
    # enough for the time step. Yade takes one krot for every contact, so it is sized by the
    # smallest sphere, whose inertia is the least: sized by the largest of a screening mix
    # (2.5x the smallest), the small spheres' rolling spring rang in a few steps and a batch ran
    # over 20x slower (0.6 s of pellets on the rod deck: 12 s of Yade against over 70 s). The
    # largest spheres' spring is then 16x softer, still reaching its cap within 1e-3 rad.
    size = min(particles['sizes'])
    krot = 0.5 * material['young'] * size / 2 * (size / 2) ** 2
    physics = Ip2_FrictMat_FrictMat_MindlinPhys(
        en=MatchMaker(algo='val', val=material['restitution']),
        es=MatchMaker(algo='val', val=material['restitution']),
        eta=rolling_friction, krot=krot if rolling_friction > 0.0 else 0.0)
    return ([Ig2_Sphere_Sphere_ScGeom6D(), Ig2_Box_Sphere_ScGeom6D(),
             Ig2_Facet_Sphere_ScGeom6D()], [physics],
            [Law2_ScGeom_MindlinPhys_Mindlin(includeMoment=rolling_friction > 0.0)])


DECK_BASE = 0.05                      # the deck's top surface at rest [m]
thickness = deck.get('thickness', 0.002)
deck_ids: list = []


def _tiles(z_top, plate, ids, count_x=5, count_y=3):
    # boxes smaller than half the cell (Yade's periodic collider needs it)
    for i in range(count_x):
        for j in range(count_y):
            ids.append(O.bodies.append(utils.box(
                ((i + 0.5) * length / count_x, (j + 0.5) * width / count_y, z_top - plate / 2),
                (length / count_x / 2, width / count_y / 2, plate / 2),
                fixed=True, material=deck_material)))


kind = deck['kind']
if kind == 'none':
    _tiles(DECK_BASE, thickness, deck_ids)
elif kind == 'slot':
    # square bars along x, gaps of the aperture across y; deck['periods'] bars across the cell
    pitch = width / deck['periods']
    bar = pitch - deck['aperture']
    segments = 5
    for j in range(deck['periods']):
        y = (j + 0.5) * pitch
        for i in range(segments):
            deck_ids.append(O.bodies.append(utils.box(
                ((i + 0.5) * length / segments, y, DECK_BASE - thickness / 2),
                (length / segments / 2, bar / 2, thickness / 2),
                fixed=True, material=deck_material)))
elif kind == 'round':
    # a plate of facets with one round hole per square of side pitch (a 16-gon whose inscribed
    # circle is the hole: a sphere of the aperture's diameter just fits)
    pitch = deck['pitch']
    sides = 16
    radius = deck['aperture'] / 2 / math.cos(math.pi / sides)
    nx, ny = round(length / pitch), round(width / pitch)
    for i in range(nx):
        for j in range(ny):
            cx, cy = (i + 0.5) * pitch, (j + 0.5) * pitch
            ring = [(cx + radius * math.cos(math.pi / 4 + 2 * math.pi * k / sides),
                     cy + radius * math.sin(math.pi / 4 + 2 * math.pi * k / sides))
                    for k in range(sides)]
            corners = [(cx + pitch / 2 * math.copysign(1, math.cos(math.pi / 4 + math.pi / 2 * c)),
                        cy + pitch / 2 * math.copysign(1, math.sin(math.pi / 4 + math.pi / 2 * c)))
                       for c in range(4)]
            triangles = []
            for c in range(4):
                for k in range(4 * c - 2, 4 * c + 2):
                    triangles.append((corners[c], ring[k % sides], ring[(k + 1) % sides]))
                triangles.append((corners[c], corners[(c + 1) % 4], ring[(4 * c + 2) % sides]))
            for triangle in triangles:
                deck_ids.append(O.bodies.append(utils.facet(
                    [(x, y, DECK_BASE) for x, y in triangle], fixed=True,
                    material=deck_material)))
    thickness = 0.0
else:
    raise SystemExit(f'unknown deck kind {kind!r}')

gate_ids: list = []
screening = kind != 'none'
if screening:
    _tiles(DECK_BASE + 0.001, 0.001, gate_ids)
surface = DECK_BASE + (0.001 if screening else 0.0)

# spheres placed at random in a loose column above the deck, none overlapping another or its
# periodic images
sizes, counts = particles['sizes'], particles['counts']
placed: list = []
classes: list = []
solid_volume = sum(c * math.pi / 6 * d ** 3 for d, c in zip(sizes, counts))
column = solid_volume / (length * width * 0.25)
order = [index for index, count in enumerate(counts) for _ in range(count)]
random.shuffle(order)
positions = np.zeros((0, 3))
radii = np.zeros(0)
for index in order:
    r = sizes[index] / 2
    for _attempt in range(100000):
        p = np.array([random.uniform(0, length), random.uniform(0, width),
                      random.uniform(surface + r + 0.0005, surface + r + 0.0005 + column)])
        if len(radii):
            d = positions - p
            d[:, 0] -= length * np.round(d[:, 0] / length)
            d[:, 1] -= width * np.round(d[:, 1] / width)
            if np.any(np.einsum('ij,ij->i', d, d) < (radii + r + 1e-5) ** 2):
                continue
        break
    else:
        raise SystemExit('could not place every sphere: the column is too full')
    positions = np.vstack([positions, p])
    radii = np.append(radii, r)
    body = utils.sphere(tuple(p), r, material=sphere_material)
    body.state.blockedDOFs = 'XYZ' if blocked else ''
    placed.append(O.bodies.append(body))
    classes.append(index)
class_of = dict(zip(placed, classes))
start_x = {}

O.engines = [
    ForceResetter(),
    InsertionSortCollider([Bo1_Sphere_Aabb(), Bo1_Box_Aabb(), Bo1_Facet_Aabb()]),
    InteractionLoop(*contact_functors()),
    TranslationEngine(ids=deck_ids + gate_ids, translationAxis=(1, 0, 0), velocity=0.0,
                      label='drive'),
    NewtonIntegrator(gravity=tuple(gravity), damping=0.0),
]
smallest = min(sizes) / 2
O.dt = case.get('dt_factor', 0.3) * utils.PWaveTimeStep()
sim_time = [0.0]


def drive_deck():
    """Set the deck's velocity to the tray's at this step's midpoint."""
    phase = ((O.time + 0.5 * O.dt) / period % 1.0) * samples
    low = int(phase) % samples
    weight = phase - int(phase)
    vx, vz = velocity_table[low] * (1 - weight) + velocity_table[(low + 1) % samples] * weight
    speed = math.hypot(vx, vz)
    if speed > 0.0:
        drive.translationAxis = (vx / speed, 0.0, vz / speed)
    drive.velocity = speed


O.engines = O.engines + [PyRunner(command='drive_deck()', iterPeriod=1)]
drive = [e for e in O.engines if e.label == 'drive'][0]

settle_cycles = case['settle_cycles']
measure_cycles = case['measure_cycles']
blocks = case.get('blocks', 4)
passages: list = []
largest_speed = [0.0]
block_speeds, block_depths = [], []
wall = time.time()


def deck_top():
    """Return the deck's top surface height now (it moves with the tray)."""
    return O.bodies[deck_ids[0]].state.pos[2] + (thickness / 2 if kind != 'round' else 0.0)


def retire(body_id):
    """Take a body out of the run: it touches nothing from now on.

    Erasing bodies from a periodic cell hung Yade 2023.02a here; a body with mask 0 is never
    paired by the collider, and a static one is never moved.
    """
    body = O.bodies[body_id]
    body.mask = 0
    body.dynamic = False
    body.state.vel = (0.0, 0.0, 0.0)


def sweep_passages(opened_at):
    """Take every sphere that is through the screen out of the run, with its record."""
    bottom = deck_top() - thickness
    for body_id in list(class_of):
        body = O.bodies[body_id]
        if body.state.pos[2] < bottom - body.shape.radius:
            passages.append((O.time - opened_at, class_of[body_id],
                             body.state.pos[0] - start_x[body_id]))
            del class_of[body_id]
            retire(body_id)


def run_cycles(cycles, opened_at=None, measure=False):
    """Run about ``cycles`` crank cycles; with ``measure``, the mean speed and depth over them.

    The speed is each sphere's displacement along x over the block, over the block's time, for
    the spheres on the deck at both ends (exact, where sampled velocities would alias on the
    cycle); the depth samples the centres ten times a cycle.
    """
    steps_per_cycle = max(1, int(round(period / O.dt)))
    check = max(1, steps_per_cycle // 10)
    began = O.time
    start = {i: O.bodies[i].state.pos[0] for i in class_of}
    depth_sum, count = 0.0, 0
    for _ in range(max(1, int(round(cycles * steps_per_cycle / check)))):
        O.run(check, True)
        live = list(class_of)
        if not live:
            break
        velocity = np.array([O.bodies[i].state.vel for i in live])
        largest_speed[0] = max(largest_speed[0], float(np.max(np.linalg.norm(velocity, axis=1))))
        if measure:
            heights = np.array([O.bodies[i].state.pos[2] for i in live]) - deck_top()
            depth_sum += 2.0 * float(np.mean(heights))
            count += 1
        if opened_at is not None:
            sweep_passages(opened_at)
    if not measure or not count:
        return None, None
    moved = [O.bodies[i].state.pos[0] - x for i, x in start.items() if i in class_of]
    speed = float(np.mean(moved)) / (O.time - began) if moved else None
    return speed, depth_sum / count


if screening:
    run_cycles(case.get('gate_cycles', 3))
    drive.ids = deck_ids
    for body_id in gate_ids:
        retire(body_id)
    opened = O.time
    for body_id in class_of:
        start_x[body_id] = O.bodies[body_id].state.pos[0]
    for _ in range(blocks):
        speed, depth = run_cycles(measure_cycles / blocks, opened_at=opened, measure=True)
        block_speeds.append(speed)
        block_depths.append(depth)
    remaining = [(class_of[i], O.bodies[i].state.pos[0] - start_x[i]) for i in class_of]
else:
    run_cycles(settle_cycles)
    for _ in range(blocks):
        speed, depth = run_cycles(measure_cycles / blocks, measure=True)
        block_speeds.append(speed)
        block_depths.append(depth)
    remaining = []

result = {
    'case': case['name'], 'spheres': len(placed), 'steps': O.iter, 'dt': O.dt,
    'simulated_s': O.time, 'wall_s': time.time() - wall,
    'block_speeds_m_s': block_speeds, 'block_depths_m': block_depths,
    'largest_sphere_speed_m_s': largest_speed[0],
    'passages': passages, 'remaining': remaining,
    'counts': counts, 'sizes': sizes,
}
with open(RESULT, 'w', encoding='utf-8') as result_file:
    json.dump(result, result_file)
print(f'DEM {case["name"]}: {len(placed)} spheres, {O.time:.2f} s simulated in '
      f'{result["wall_s"]:.1f} s; speeds {block_speeds}')
