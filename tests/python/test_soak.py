"""The short soak of the test command (issue 12): 120 s of hover at 10 x real time with
telemetry streaming (tests/python/soak.py; the 1-hour real-time soak is documented in
docs/reliability.md). Resident memory flat after warm-up (< 1 MiB growth over the last three
quarters), adaptive estimates finite and no larger at the end than in the first quarter plus
half, the hover held within 2 cm after the climb, nothing panicked. Deadline misses are
reported, not asserted (they depend on the machine's load)."""

import json

from soak import soak


def test_short_soak_faster_than_real_time():
    r = soak(10.0, 120.0)
    print(json.dumps(r, indent=2))
    assert not r["panicked"], r
    assert r["sim_reached_s"] >= 119.0, r
    assert r["rss_growth_kib"] is not None and r["rss_growth_kib"] < 1024, r
    assert r["estimates_finite"] and r["estimates_samples"] > 100, r
    assert r["estimates_max_last_quarter"] <= 1.5 * r["estimates_max_first_quarter"] + 1e-6, r
    assert r["hover_error_max_m_after_20s"] < 0.02, r
    assert r["deadline_misses"] is not None, r
