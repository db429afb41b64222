"""Tests of campaign checkpoints (omr_freq.checkpoint and ``run(..., checkpoint=...)``): a
resumed campaign equals an undisturbed one bit for bit, a torn last record (a write cut short,
or one still being written) is ignored and repaired, a corrupted or foreign file is refused
naming what is wrong, a file in use is refused."""

from __future__ import annotations

import struct
import threading
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from omr_freq.campaigns import montecarlo as mc
from omr_freq.campaigns.checkpoint import (
    FILE_MAGIC,
    Checkpoint,
    encode_arrays,
    frame,
    read_checkpoint,
)
from omr_freq.cli import main
from omr_freq.errors import CheckpointError
from omr_freq.studies.ren2020.scenarios import scenario

SHORT = replace(scenario("circle"), duration=3.0)
CAMPAIGN = mc.Campaign(
    SHORT, observers=("seso",), controllers=("npd", "lpd"), parameters={"m": 0.2, "p1": 0.2},
    q0={"x": 0.05},
)  # fmt: skip


@pytest.fixture(scope="module")
def reference() -> mc.CampaignResult:
    """The undisturbed campaign: 20 runs in process, no checkpoint."""
    return mc.run(CAMPAIGN, 20, seed=5, executor="serial")


def assert_same(a: mc.CampaignResult, b: mc.CampaignResult) -> None:
    """Every draw and every metric bit for bit."""
    assert a.runs == b.runs
    for k in a.parameters:
        assert np.array_equal(a.parameters[k], b.parameters[k]), f"draws of {k}"
    for name in ("q0", "q_dot0", "noise_seeds", "sensor_seeds"):
        assert np.array_equal(getattr(a, name), getattr(b, name)), name
    for pair, values in a.metrics.items():
        for k, v in values.items():
            assert np.array_equal(v, b.metrics[pair][k], equal_nan=True), f"{pair} {k}"
    assert a.failures == b.failures


def _ckpt(tmp_path: Path, runs: int = 10, **kw: object) -> Path:
    path = tmp_path / "campaign.ckpt"
    mc.run(CAMPAIGN, runs, seed=5, executor="serial", checkpoint=path, chunk_size=5, **kw)
    return path


def test_round_trip_and_nothing_run_twice(
    tmp_path: Path, reference: mc.CampaignResult, monkeypatch: pytest.MonkeyPatch
) -> None:
    """A campaign with a checkpoint equals one without; the file holds its identity and one
    record per chunk; run again on the full file, nothing is integrated."""
    path = tmp_path / "c.ckpt"
    r = mc.run(CAMPAIGN, 20, seed=5, executor="serial", checkpoint=path, chunk_size=5)
    assert_same(reference, r)
    identity, records, torn = read_checkpoint(path)
    assert torn == 0 and [m["start"] for _, m in records] == [0, 5, 10, 15]
    assert identity["seed"] == 5 and identity["pairs"] == ["seso+npd", "seso+lpd"]
    assert identity["toolkit"].startswith("omr_freq ") and identity["method"] == "RK45"
    assert identity["parameters"] == {
        "m": "Uniform(half_width=0.2)",
        "p1": "Uniform(half_width=0.2)",
    }
    from omr_freq.sim import batch

    def no_runs(*args: object) -> None:
        raise AssertionError("a completed run was integrated again")

    monkeypatch.setattr(batch, "batch_metrics", no_runs)
    assert_same(reference, mc.run(CAMPAIGN, 20, seed=5, executor="serial", checkpoint=path))


def test_resume_after_a_shorter_campaign(tmp_path: Path, reference: mc.CampaignResult) -> None:
    """10 runs checkpointed, then 20 asked with the same file: the first 10 are read, the rest
    run (in other chunks, on a process pool), and the result is the undisturbed 20-run one."""
    path = _ckpt(tmp_path, 10)
    r = mc.run(CAMPAIGN, 20, seed=5, executor=2, checkpoint=path, chunk_size=3)
    assert_same(reference, r)
    _, records, _ = read_checkpoint(path)
    assert sorted(m["start"] for _, m in records) == [0, 5, 10, 13, 16, 19]
    shorter = mc.run(CAMPAIGN, 7, seed=5, executor="serial", checkpoint=path)
    assert np.array_equal(shorter.q0, reference.q0[:7]), "fewer runs than the file holds"


def test_a_record_being_written_stays_readable(
    tmp_path: Path, reference: mc.CampaignResult
) -> None:
    """While a writer is half-way through appending a record (here: its first half written and
    flushed, the rest held back in another thread), a reader sees the whole records before it;
    a campaign resumed from a file whose last write was cut short ignores the torn tail, cuts it
    off and gives the undisturbed numbers."""
    path = _ckpt(tmp_path, 10)
    arrays = {"values": np.zeros((2, 1, 12))}
    rec = frame(encode_arrays(arrays, {"start": 10, "stop": 11, "messages": []}))
    half = threading.Event()
    go_on = threading.Event()

    def writer() -> None:
        with open(path, "ab") as f:
            f.write(rec[: len(rec) // 2])
            f.flush()
            half.set()
            go_on.wait(5.0)

    t = threading.Thread(target=writer)
    t.start()
    assert half.wait(5.0)
    _, records, torn = read_checkpoint(path)
    go_on.set()
    t.join()
    assert [m["start"] for _, m in records] == [0, 5] and torn == len(rec) // 2
    r = mc.run(CAMPAIGN, 20, seed=5, executor="serial", checkpoint=path, chunk_size=5)
    assert_same(reference, r)
    _, records, torn = read_checkpoint(path)
    assert torn == 0 and [m["start"] for _, m in records] == [0, 5, 10, 15], "the tail cut off"


def _corrupt(path: Path, how: str) -> None:
    data = bytearray(path.read_bytes())
    first = len(FILE_MAGIC) + 16 + struct.unpack_from("<Q", data, len(FILE_MAGIC) + 4)[0]
    if how == "magic":
        data[:4] = b"PK\x03\x04"
    elif how == "bitflip":  # inside the first chunk record, a second one after it
        data[first + 16 + 40] ^= 0x01
    elif how == "header":  # a record header replaced by junk mid-file
        data[first : first + 4] = b"JUNK"
    elif how == "identity":
        data = data[: len(FILE_MAGIC) + 10]
    elif how == "undecodable":  # a record with a valid checksum that is no chunk
        data += frame(b"not a chunk record at all")
    path.write_bytes(bytes(data))


@pytest.mark.parametrize(
    ("how", "match"),
    [
        ("magic", "is not an omr-freq campaign checkpoint"),
        ("bitflip", "corrupted: the record at byte .* fails its checksum and more follows"),
        ("header", "corrupted: no record starts at byte"),
        ("identity", "corrupted: its identity record is missing or damaged"),
        ("undecodable", "corrupted: chunk record 2 cannot be decoded"),
    ],
)
def test_a_corrupted_checkpoint_is_refused(tmp_path: Path, how: str, match: str) -> None:
    """A damaged file is refused before anything runs, saying what is wrong and the fix."""
    path = _ckpt(tmp_path, 10)
    _corrupt(path, how)
    with pytest.raises(CheckpointError, match=match) as info:
        mc.run(CAMPAIGN, 10, seed=5, executor="serial", checkpoint=path)
    assert str(path) in str(info.value)


@pytest.mark.parametrize(
    ("change", "match"),
    [
        ({"seed": 6}, "seed is 5 in the file, 6 now"),
        ({"campaign": replace(CAMPAIGN, parameters={"m": 0.3})}, r"parameters: m is .*0\.2"),
        ({"campaign": replace(CAMPAIGN, rtol=1e-7)}, "rtol is 3e-06 in the file, 1e-07 now"),
        ({"campaign": replace(CAMPAIGN, method="DOP853")}, "method is \"RK45\" in the file"),
        ({"campaign": replace(CAMPAIGN, controllers=("npd",))}, "pairs is"),
        ({"campaign": replace(CAMPAIGN, scenario=replace(SHORT, duration=2.0))},
         "loops: seso\\+npd is .*duration=3.0.* in the file, .*duration=2.0"),
    ],
)  # fmt: skip
def test_a_foreign_checkpoint_is_refused(tmp_path: Path, change: dict, match: str) -> None:
    """A file of another campaign is refused, naming what differs."""
    path = _ckpt(tmp_path, 5)
    args = {"campaign": CAMPAIGN, "seed": 5} | change
    with pytest.raises(CheckpointError, match="holds another campaign: .*" + match):
        mc.run(args["campaign"], 5, seed=args["seed"], executor="serial", checkpoint=path)


def test_a_checkpoint_in_use_is_refused(tmp_path: Path) -> None:
    """Two campaigns cannot append to one file at once."""
    path = _ckpt(tmp_path, 5)
    with Checkpoint.open(path, mc.identity(CAMPAIGN, 5)):
        with pytest.raises(CheckpointError, match="in use by another campaign"):
            mc.run(CAMPAIGN, 10, seed=5, executor="serial", checkpoint=path)


def test_cli_refuses_a_foreign_checkpoint(tmp_path: Path, capsys: pytest.CaptureFixture) -> None:
    """On the command line: exit 2, one line naming what differs, no traceback."""
    path = tmp_path / "cli.ckpt"
    argv = ["montecarlo", "circle", "--runs", "2", "--jobs", "1", "--checkpoint", str(path)]
    assert main([*argv, "--json"]) == 0
    capsys.readouterr()
    assert main([*argv, "--seed", "1"]) == 2
    err = capsys.readouterr().err
    assert "seed is 0 in the file, 1 now" in err and "Traceback" not in err, err
