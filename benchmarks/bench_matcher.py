# Copyright 2026 shaker_twin maintainers
# Licensed under the Apache License, Version 2.0 (see package.xml).

"""Benchmark: the recorder's crank-to-output matching (StampMatcher), per crank sample.

``record`` of the twin's topics feeds every crank sample to the matcher of each of the 11
output topics, and each output message to its own: 22 calls per crank sample, 22,000 a second
at 1 kHz, in the recorder's hot path. Timed here on a straight run and on a looping one (the
same 4 s of stamps three times, with outputs arriving up to three samples late across each
seam), beside the recorder's other per-message bookkeeping (``SequenceGaps.take``, 12 calls a
crank sample) and a fixed pure-Python reference workload, all in the same process. Run from the
repository's top:

    python -m benchmarks.bench_matcher [--update BENCHMARKS.md]
"""

from benchmarks.report import benchmark_parser, best_of, publish, reference_workload
from shaker_twin.bags.sequence import SequenceGaps, StampMatcher

SECTION = 'matcher'
OUTPUTS = 11
SAMPLES = 12_000
PERIOD_NS = 1_000_000
LOOP_SAMPLES = 4000


def _matching(looping: bool) -> None:
    matchers = [StampMatcher() for _ in range(OUTPUTS)]
    late: list[int] = []
    for index in range(SAMPLES):
        stamp = (index % LOOP_SAMPLES if looping else index) * PERIOD_NS
        for matcher in matchers:
            matcher.crank(stamp)
        late.append(stamp)
        if len(late) > 3:                   # each output three samples after its crank
            output = late.pop(0)
            for matcher in matchers:
                matcher.output(output)
    for matcher in matchers:
        matcher.finish()
        assert matcher.missing == 0, matcher.missing


def _sequence_gaps() -> None:
    gaps = [SequenceGaps() for _ in range(OUTPUTS + 1)]
    for number in range(1, SAMPLES + 1):
        for gap in gaps:
            gap.take(number)


def run() -> list[str]:
    """Time the matching and its baseline; return the section's results, as lines."""
    reference = reference_workload()
    straight = best_of(lambda: _matching(False), 5)
    looping = best_of(lambda: _matching(True), 5)
    baseline = best_of(_sequence_gaps, 5)
    reference_after = reference_workload()
    per_sample = 1e6 / SAMPLES
    lines = ['| case | per crank sample [us] | at 1 kHz [% of a core] | / sequence gaps '
             '| / reference |', '| --- | --- | --- | --- | --- |']
    for name, seconds in (('straight run', straight), ('looping replay (3 loops of 4 s)', looping),
                          ('baseline: sequence gaps, 12 topics', baseline)):
        lines.append(f'| {name} | {seconds * per_sample:.2f} | {seconds / SAMPLES * 1e5:.2f} | '
                     f'{seconds / baseline:.2f} | {seconds / reference:.1f} |')
    lines += ['', f'(Best of 5 each; reference workload {reference * 1e3:.1f} ms before, '
              f'{reference_after * 1e3:.1f} ms after.)']
    return lines


def main() -> None:
    """Run the benchmark; print its section, and write it with ``--update``."""
    args = benchmark_parser(__doc__).parse_args()
    publish(SECTION, 'Crank-to-output matching in the recorder: 11 output topics, every '
            'crank sample and output message through StampMatcher; beside SequenceGaps.take '
            'for 12 topics and the reference workload, in one process.', run(),
            'python -m benchmarks.bench_matcher --update BENCHMARKS.md', args.update)


if __name__ == '__main__':
    main()
