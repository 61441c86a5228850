# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""``replay``'s controls: rosbag2's services and two parameters on its node, and the keyboard.

The services have rosbag2's names and, where ``rosbag2_interfaces`` is installed (a ROS
install), its types, so ``ros2 service call /replay/pause rosbag2_interfaces/srv/Pause`` works
as it does on ``ros2 bag play``. Without it (the PyPI wheels) the same names take
``std_srvs/srv/Trigger``: success and a message say what happened (``is_paused``: success is
the answer), and the rate and the position are set through the node's parameters ``rate``
and ``seek_s`` (seconds from the bag's start), which work with either.
"""

import os
import select
import sys
import termios
import threading
import tty
from typing import Callable

from rcl_interfaces.msg import SetParametersResult
from rclpy.node import Node
from rclpy.parameter import Parameter

from shaker_twin.bags.playback import Playback, PlaybackError

#: How much the up and down keys change the rate (rosbag2's step).
RATE_STEP = 1.1
#: The escape sequences of the arrow keys a terminal sends.
RIGHT, UP, DOWN = b'\x1b[C', b'\x1b[A', b'\x1b[B'


def offer_controls(node: Node, playback: Playback, log: Callable[[str], None]) -> str:
    """Create the control services and parameters on ``node``; return the services' types."""
    try:
        from rosbag2_interfaces import srv as rosbag2_srv
    except ImportError:
        rosbag2_srv = None

    def pause(request, response):
        playback.pause()
        log('replay: paused')
        return _answer(response, True, 'paused')

    def resume(request, response):
        playback.resume()
        log('replay: resumed')
        return _answer(response, True, 'playing')

    def toggle(request, response):
        paused = playback.toggle_paused()
        log(f'replay: {"paused" if paused else "resumed"}')
        return _answer(response, True, 'paused' if paused else 'playing')

    def is_paused(request, response):
        if hasattr(response, 'paused'):
            response.paused = playback.paused
            return response
        return _answer(response, playback.paused, 'paused' if playback.paused else 'playing')

    def play_next(request, response):
        stepped = playback.play_next()
        return _answer(response, stepped, 'played the next message' if stepped else
                       'not paused: play_next plays one message of a paused replay')

    if rosbag2_srv is not None:
        kinds = {'pause': rosbag2_srv.Pause, 'resume': rosbag2_srv.Resume,
                 'toggle_paused': rosbag2_srv.TogglePaused, 'is_paused': rosbag2_srv.IsPaused,
                 'play_next': rosbag2_srv.PlayNext}
    else:
        from std_srvs.srv import Trigger
        kinds = dict.fromkeys(('pause', 'resume', 'toggle_paused', 'is_paused', 'play_next'),
                              Trigger)
    for name, callback in (('pause', pause), ('resume', resume), ('toggle_paused', toggle),
                           ('is_paused', is_paused), ('play_next', play_next)):
        node.create_service(kinds[name], f'~/{name}', callback)
    if rosbag2_srv is not None:
        def set_rate(request, response):
            return _answer(response, _apply(log, playback.set_rate, request.rate), '')

        def seek(request, response):
            stamp = request.time.sec * 1_000_000_000 + request.time.nanosec
            return _answer(response, _apply(log, playback.seek, stamp), '')

        node.create_service(rosbag2_srv.SetRate, '~/set_rate', set_rate)
        node.create_service(rosbag2_srv.Seek, '~/seek', seek)
    node.declare_parameter('rate', playback.rate)
    node.declare_parameter('seek_s', 0.0)

    def on_parameters(parameters: list[Parameter]) -> SetParametersResult:
        for parameter in parameters:
            try:
                if parameter.name == 'rate':
                    playback.set_rate(float(parameter.value))
                elif parameter.name == 'seek_s':
                    playback.seek(playback.start_ns + round(float(parameter.value) * 1e9))
            except (PlaybackError, TypeError, ValueError) as error:
                return SetParametersResult(successful=False, reason=f'{parameter.name}: {error}')
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(on_parameters)
    return 'rosbag2_interfaces' if rosbag2_srv is not None else 'std_srvs/Trigger'


def _answer(response, success: bool, message: str):
    # rosbag2's Pause, Resume and TogglePaused responses are empty; Trigger's say more
    if hasattr(response, 'success'):
        response.success = success
    if hasattr(response, 'message'):
        response.message = message
    return response


def _apply(log: Callable[[str], None], control: Callable[[int | float], None],
           value: int | float) -> bool:
    try:
        control(value)
    except PlaybackError as error:
        log(f'replay: refused: {error}')
        return False
    return True


class Keyboard:
    """Space, right arrow, up and down on the terminal replay runs in (nothing elsewhere)."""

    def __init__(self, playback: Playback, log: Callable[[str], None]):
        self.playback, self.log = playback, log
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self._saved: list | None = None

    def start(self) -> None:
        """Take the keys, if stdin is a terminal (the terminal is put back by :meth:`stop`)."""
        if not sys.stdin.isatty():
            return
        descriptor = sys.stdin.fileno()
        try:
            self._saved = termios.tcgetattr(descriptor)
            tty.setcbreak(descriptor)
        except termios.error:
            return
        self.log('replay: space pauses and resumes, -> plays the next message, up and down '
                 'change the rate')
        self._thread = threading.Thread(target=self._read, args=(descriptor,), daemon=True)
        self._thread.start()

    def stop(self) -> None:
        """Stop taking keys and put the terminal back as it was."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        if self._saved is not None:
            termios.tcsetattr(sys.stdin.fileno(), termios.TCSADRAIN, self._saved)
            self._saved = None

    def _read(self, descriptor: int) -> None:
        pending = b''
        while not self._stop.is_set():
            ready, _, _ = select.select([descriptor], [], [], 0.1)
            if not ready:
                continue
            chunk = os.read(descriptor, 16)
            if not chunk:
                return
            pending += chunk
            while pending:
                pending = self.key(pending)
                if pending.startswith(b'\x1b') and len(pending) < 3:
                    break           # the rest of an arrow's sequence is on its way

    def key(self, keys: bytes) -> bytes:
        """Act on the first key of ``keys``; return the keys after it."""
        playback = self.playback
        if keys.startswith(b' '):
            self.log(f'replay: {"paused" if playback.toggle_paused() else "resumed"}')
            return keys[1:]
        if keys.startswith(RIGHT):
            if not playback.play_next():
                self.log('replay: -> plays one message of a paused replay (space pauses)')
            return keys[3:]
        for sequence, factor in ((UP, RATE_STEP), (DOWN, 1.0 / RATE_STEP)):
            if keys.startswith(sequence):
                if _apply(self.log, playback.set_rate, playback.rate * factor):
                    self.log(f'replay: rate {playback.rate:.3g}')
                return keys[3:]
        if keys.startswith(b'\x1b') and len(keys) < 3:
            return keys
        return keys[1:]           # a key that means nothing here
