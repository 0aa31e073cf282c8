"""Rows stream to files and to bounded observers; nothing per row needs to stay in memory."""

import numpy as np
import pytest
from master_support import chain_system
from numpy.testing import assert_array_equal

from auvcosim.master import EnvelopeRecorder, MemoryRecorder, Result, Simulator


@pytest.fixture(scope="module")
def long_chain(fixture_fmus, tmp_path_factory):
    """ramp (slope 2) -> gain (3) -> integrator, 2 s at 1 ms: 2001 rows."""
    return chain_system(tmp_path_factory.mktemp("long") / "c", fixture_fmus, slope=2.0, k=3.0, stop=2.0, step=1e-3)


def _check_envelope(env: EnvelopeRecorder, full: MemoryRecorder, names):
    """Every bucket's min and max are those of the rows it covers; buckets tile the run."""
    t, lo, hi = env.envelope()
    data = full.data
    start = np.searchsorted(data["time"], t)
    assert start[0] == 0 and np.all(np.diff(start) > 0)
    ends = list(start[1:]) + [len(data)]
    for name in names:
        col = data[name]
        assert_array_equal(lo[name], [col[a:b].min() for a, b in zip(start, ends)], err_msg=name)
        assert_array_equal(hi[name], [col[a:b].max() for a, b in zip(start, ends)], err_msg=name)


@pytest.mark.parametrize("max_buckets", [1, 7, 300, 5000])
def test_envelope_is_bounded_and_exact_per_bucket(long_chain, max_buckets):
    names = ["src.n", "src.odd", "gain.y", "int.x"]  # a counter, an alternating 0/1, two ramps
    env = EnvelopeRecorder(names, max_buckets=max_buckets, interval=1)
    full = MemoryRecorder(names, interval=1)
    with Simulator(long_chain) as sim:
        sim.run(record=[], observers=[env, full])
    n_rows = 2001
    t, lo, hi = env.envelope()
    assert env.rows_seen == n_rows
    assert len(t) <= max(2 * max_buckets, 1) + 1
    if max_buckets >= n_rows:  # one row per bucket: the exact values
        assert env.bucket_rows == 1 and len(t) == n_rows
        assert_array_equal(lo["gain.y"], full.data["gain.y"])
    else:
        assert len(t) >= max_buckets
    _check_envelope(env, full, names)
    # the alternating signal is seen at both levels wherever a bucket holds two rows or more
    wide = np.diff(np.append(np.searchsorted(full.data["time"], t), n_rows)) > 1
    assert np.all(lo["src.odd"][wide] == 0) and np.all(hi["src.odd"][wide] == 1)


def test_keep_false_keeps_no_rows_while_the_csv_gets_them_all(long_chain, tmp_path):
    csv = tmp_path / "all.csv"
    with Simulator(long_chain) as sim:
        streamed = sim.run(keep=False, output_csv=csv, record=["int.x"])
        kept = sim.run(record=["int.x"])
    assert len(streamed) == 0 and streamed.meta["steps"] == 2000 and not streamed.partial
    back = Result.from_csv(csv)
    assert len(back) == 2001
    assert_array_equal(back["int.x"], kept["int.x"])


def test_envelope_rejects_a_bad_bound():
    with pytest.raises(ValueError, match="max_buckets = 0 must be >= 1"):
        EnvelopeRecorder(["a.b"], max_buckets=0)
