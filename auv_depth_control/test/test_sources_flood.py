"""SourceTracker under a rogue writer (issue 18): only the incumbent's samples are used, and
not one sample of another writer, whatever the other's rate, bursts, lost samples or where
its numbers start (below the incumbent's and crossing them, just below, far above); a
doubtful crossing costs the incumbent a few samples, not the loop. Synthetic arrivals,
seeded: counts, not wall time."""

import random

import pytest

from auv_depth_control.sources import SourceTracker

GOOD_RATE = 50.0     # Hz, the incumbent
GOOD_START = 3000    # its first number when the test begins (it has been running)


def _arrivals(seed, rogue_start=1, rate=20000.0, burst=20, drop=0.3, steady=None,
              good_loss=0.0, rogues=1):
    """(source time, who, number) of the incumbent (4 s) and rogues from t = 0.5 s."""
    rng = random.Random(seed)
    ev = [(k / GOOD_RATE, 'good', GOOD_START + k) for k in range(200)
          if k < 10 or rng.random() >= good_loss]
    for r in range(rogues):
        ev += _rogue(rng, rogue_start, rate, burst, drop, steady, 0.5 + r * 7e-6)
    ev.sort()
    return ev, rng


def _rogue(rng, rogue_start, rate, burst, drop, steady, t):
    ev = []
    seq = rogue_start - 1
    while t < 4.0:
        if steady:
            seq += 1
            ev.append((t, 'rogue', seq))
            t += 1.0 / steady
            continue
        for j in range(burst):   # a tight publish loop: bursts, then a sleep
            seq += 1
            if rng.random() >= drop:   # lost in the reader's queue: a gap in the numbers
                ev.append((t + j * 15e-6, 'rogue', seq))
        t += burst / rate
    return ev


def _run(ev, rng):
    tr = SourceTracker()
    used_rogue, refused_good, run, longest = 0, 0, 0, 0
    for src, who, seq in ev:
        tr.offer(seq, src + rng.random() * 1e-3, src)   # arrival: up to 1 ms later
        if who == 'rogue':
            used_rogue += tr.use
        elif tr.use:
            run = 0
        else:
            refused_good += 1
            run += 1
            longest = max(longest, run)
    return used_rogue, refused_good, longest, tr


CASES = {
    'flood 20 kHz from 1, 30 % lost': {},
    'flood 20 kHz, none lost': {'drop': 0.0},
    'flood 20 kHz, 60 % lost': {'drop': 0.6},
    'flood 3 kHz': {'rate': 3000.0, 'burst': 3},
    'flood 7 kHz starting just below': {'rate': 7000.0, 'burst': 7, 'rogue_start': 3010},
    'flood starting far above': {'rogue_start': 10 ** 6},
    'flood while the incumbent loses 20 %': {'good_loss': 0.2},
    'a 100 Hz rogue crossing': {'steady': 100.0, 'rogue_start': 2985},
    'a 200 Hz rogue crossing': {'steady': 200.0, 'rogue_start': 2950},
    'a 50 Hz rogue (same rate)': {'steady': 50.0},
    'two 10 kHz floods started together': {'rate': 10000.0, 'burst': 10, 'rogues': 2},
    'three 7 kHz floods from just below': {'rate': 7000.0, 'burst': 7, 'rogues': 3,
                                           'rogue_start': 3005},
}


@pytest.mark.parametrize('seed', range(6))
@pytest.mark.parametrize('case', CASES)
def test_no_sample_of_a_rogue_is_used_and_the_incumbent_keeps_control(case, seed):
    ev, rng = _arrivals(seed, **CASES[case])
    used_rogue, refused_good, longest, tr = _run(ev, rng)
    assert used_rogue == 0, f'{case}: {used_rogue} rogue samples used'
    # A crossing refuses a few incumbent samples (doubt), never 25 in a row (0.5 s, the
    # watchdog): the loop goes on on the incumbent.
    assert longest < 25, f'{case}: {longest} incumbent samples refused in a row'
    assert refused_good <= 30, refused_good
    assert tr.writers_seen == 1 + CASES[case].get('rogues', 1)


def test_the_first_sample_of_a_rogue_numbered_above_the_incumbent_is_not_used():
    tr = SourceTracker()
    for k in range(20):
        tr.offer(500 + k, 0.02 * k)
        assert tr.use
    tr.offer(900, 0.4005)          # a jump no 50 Hz writer makes in 0.5 ms: another writer
    assert not tr.use and tr.live(0.4005) == 2
    tr.offer(520, 0.41)            # the incumbent goes on
    assert tr.use


def test_while_two_writers_cannot_be_told_apart_nothing_is_used():
    """Same rate, numbers 2 apart: which is whose cannot be decided, so nothing is used
    (the watchdog's failsafe), until one of them stops."""
    tr = SourceTracker(0.5)
    for k in range(20):
        tr.offer(100 + k, 0.02 * k)
    used = []
    for k in range(20, 60):
        tr.offer(100 + k, 0.02 * k)
        used.append(tr.use)
        tr.offer(100 + k - 2, 0.02 * k + 0.001)
        used.append(tr.use)
    assert not any(used[2:])
    for k in range(60, 100):   # the rogue stopped: the incumbent alone again after 0.5 s
        tr.offer(100 + k, 0.02 * k)
    assert tr.use and tr.live(0.02 * 99) == 1


def test_a_silent_incumbent_hands_over_and_the_newcomer_is_used():
    tr = SourceTracker(0.7)
    for k in range(50):
        tr.offer(1000 + k, 0.02 * k)
    last = 0.02 * 49
    tr.offer(1, last + 0.1)        # a restarted plant while the old one is still in the window
    assert not tr.use
    used = []
    for k in range(2, 8):          # the old one's window has passed: it takes over, and is
        tr.offer(k, last + 0.73 + 0.02 * k)   # used once it sends at the old rate
        used.append(tr.use)
    assert tr.takeovers == 1 and used[-1] and not used[0]


def test_a_flood_that_outlives_a_stalled_incumbent_does_not_take_over_at_once():
    tr = SourceTracker(0.7)
    for k in range(50):
        tr.offer(1000 + k, 0.02 * k)
    last, used = 0.02 * 49, []
    for k in range(1, 20000):      # the incumbent stalls; a 5 kHz rogue goes on alone
        tr.offer(k, last + 0.01 + k * 2e-4)
        used.append(tr.use)
    assert not any(used)           # 4 s alone: not the old rate, not HOLD yet
    tr.offer(1050, last + 4.0)     # the incumbent is back, at its rate
    for k in range(1051, 1056):
        tr.offer(k, last + 4.0 + 0.02 * (k - 1050))
    assert tr.use                  # relabelled: the old writer is the incumbent again


def test_a_rogue_numbered_above_a_new_incumbent_is_not_used_before_its_rate_is_known():
    tr = SourceTracker()
    tr.offer(40, 0.0)
    tr.offer(41, 0.02)
    tr.offer(5000, 0.021)          # 20 ms after the incumbent appeared: no rate yet
    assert not tr.use and tr.live(0.021) == 2
    tr.offer(5001, 0.022)
    assert not tr.use
    tr.offer(42, 0.04)             # no rate to tell them apart by: nothing used while both live
    assert not tr.use


@pytest.mark.parametrize('seed', range(4))
def test_an_incumbent_whose_timer_a_loaded_machine_delays_keeps_control(seed):
    """The incumbent's samples come 5-35 ms apart, with a 150 ms stall now and then, while a
    20 kHz flood numbered far above it is live: at least 85 % of its samples are used (the
    rest fail the rate check: three intervals summing to under 33 ms look 1.8 times too
    fast), and none of the flood's."""
    rng = random.Random(seed)
    tr = SourceTracker()
    t, seq, events = 0.0, GOOD_START, []
    while t < 4.0:
        events.append((t, 'good', seq))
        seq += 1
        t += 0.15 if rng.random() < 0.03 else rng.uniform(0.005, 0.035)
    events += _rogue(rng, 10 ** 6, 20000.0, 20, 0.3, None, 0.5)
    events.sort()
    good = used = rogue = 0
    for src, who, n in events:
        tr.offer(n, src + rng.random() * 1e-3, src)
        if who == 'good':
            good += 1
            used += tr.use
        else:
            rogue += tr.use
    assert rogue == 0
    assert used >= 0.85 * good, (used, good)


@pytest.mark.parametrize('rogue_first', [True, False])
@pytest.mark.parametrize('gap', [1.2, 3.0])
def test_after_a_silence_of_every_writer_the_rogue_does_not_speak_first_and_win(
        rogue_first, gap):
    """Both writers go silent for longer than the window (the reader's own process stalled,
    or the network did): whichever speaks first afterwards, a writer that was not the
    incumbent before the silence is not used, and the incumbent's samples are used again
    (before: the first to speak became the only live writer and was used at once, a rogue's
    depth included: seen under load in test_reliability's two-source test)."""
    tr = SourceTracker()
    good, bad, t = 3000, 0, 0.0
    for k in range(100):               # 2 s: the incumbent alone, then a 50 Hz rogue beside
        t = 0.02 * k
        tr.offer(good + k, t)
        if k >= 50:
            bad += 1
            tr.offer(bad, t + 0.003)
    good += 99
    t += gap                           # every writer silent, then both again, at 50 Hz
    used_bad, used_good = [], []
    for k in range(1, 100):
        pair = [('bad', bad + k), ('good', good + k)]
        if not rogue_first:
            pair.reverse()
        for who, seq in pair:
            tr.offer(seq, t + 0.02 * k + (0.001 if who == pair[1][0] else 0.0))
            (used_bad if who == 'bad' else used_good).append(tr.use)
    assert not any(used_bad)
    assert all(used_good[-50:])


@pytest.mark.parametrize('seed', range(4))
def test_a_jittery_incumbent_is_not_relabelled_for_a_steady_rogue_that_never_crossed(seed):
    """A loaded machine delays the incumbent's timer (pairs of samples, then a gap) while a
    rogue at the same mean rate, numbered well below it, sends steadily: their numbers never
    cross, so no sample could be either's, and the rogue is never taken for the incumbent
    (before: the steady rogue passed the rate test that the delayed incumbent failed, and was
    relabelled the incumbent: seen in test_reliability's two-source test under load)."""
    rng = random.Random(seed)
    tr = SourceTracker()
    ev = [(0.02 * k, 'good', 20 + k) for k in range(20)]   # 0.4 s alone
    t, k = 0.4, 40
    while t < 4.0:                   # the incumbent in delayed pairs (50 Hz on average)
        for gap in rng.choice(((0.001, 0.039), (0.0005, 0.0395), (0.02, 0.02))):
            ev.append((t, 'good', k))
            k += 1
            t += gap
    ev += [(0.4 + 0.02 * j + 0.003, 'rogue', 1 + j) for j in range(180)]
    ev.sort()
    used_rogue = 0
    for src, who, seq in ev:
        tr.offer(seq, src + 1e-4, src)
        used_rogue += who == 'rogue' and tr.use
    assert used_rogue == 0, (used_rogue, tr.relabels)


@pytest.mark.parametrize('step', [20, 50])
def test_a_lossy_flood_that_jumps_past_the_incumbent_is_relabelled_not_a_failsafe(step):
    """A 200 Hz-read flood whose reader keeps only part of it (it advances `step` numbers a
    sample) starts just below the incumbent and jumps past it: the sample that lands on the
    incumbent's stream is a crossing too, so the rate puts the labels right and the
    incumbent keeps control (a relabel judged only within NEAR left both refused: 1 of 50)."""
    tr = SourceTracker()
    for k in range(50):
        tr.offer(1000 + k, 0.02 * k)
    good, rogue, t, used_good, used_rogue = 1050, 1000 - step, 0.98, 0, 0
    for i in range(2000):
        t += 0.0005
        if i % 40 == 0:
            tr.offer(good, t)
            used_good += tr.use
            good += 1
        if i % 10 == 0:
            rogue += step
            tr.offer(rogue, t + 1e-5)
            used_rogue += tr.use
    assert used_rogue == 0
    assert used_good >= 45   # of 50
