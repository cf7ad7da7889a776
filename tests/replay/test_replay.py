"""Replay and verify of logged runs; the safe reader against truncated, corrupt and hostile logs."""
from __future__ import annotations

import math
import struct
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from mcap.writer import CompressionType, Writer
from omegaconf import OmegaConf

from navexp.app.execute import execute
from navexp.config.schema import Config
from navexp.log.sink import STATE_MESSAGE, state_file_descriptor_set
from navexp.log.reader import MAGIC, LogError, parse_config, read_log
from navexp.replay.replay import main as replay_main
from navexp.replay.replay import verify

SHORT = {"env": {"start": [0.0, 2.0, 0.0], "goal": [0.5, 2.0]}}


def _short_cfg(seed=0) -> Config:
    return OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(Config), SHORT, {"seed": seed}))


@pytest.fixture(scope="module")
def run_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("run")
    s = execute(_short_cfg(3), d, ["seed=3", "env.start=[0.0,2.0,0.0]", "env.goal=[0.5,2.0]"])
    assert s["status"] == "ok"
    return d


def _rewrite(src: Path, dst: Path, state_payload=None, config_yaml=None, schema=None, drop_footer=False, result=None):
    """Write a copy of a navexp log with the given /state payload function (None from it: the message is left
    out), config text, /state schema or result record."""
    log = read_log(src)
    with open(dst, "wb") as fh:
        w = Writer(fh, compression=CompressionType.ZSTD)
        w.start(profile="", library="test")
        w.add_metadata("navexp.config", {"config_yaml": config_yaml if config_yaml is not None else log.config_yaml})
        w.add_metadata("navexp.run", log.metadata["navexp.run"])
        name, data = schema if schema is not None else ("navexp.State", log.state_schema)
        sid = w.register_schema(name=name, encoding="protobuf", data=data)
        ch = w.register_channel("/state", "protobuf", sid)
        for k, (raw, t) in enumerate(zip(log.state_raw, log.state_log_time.tolist())):
            if state_payload is not None:
                raw = state_payload(k, raw)
                if raw is None:
                    continue
            w.add_message(ch, log_time=t, data=raw, publish_time=t, sequence=k)
        w.add_metadata("navexp.result", result if result is not None else log.metadata["navexp.result"])
        w.finish()
    return dst


def _replay(argv, capsys):
    rc = replay_main(argv)
    out = capsys.readouterr()
    return rc, out.out, out.err


# -- figures and verify -------------------------------------------------------------------------------------------
def test_reader_matches_the_protobuf_library(run_dir):
    """Every /state row decoded by the reader equals a decode by the protobuf runtime with the current schema."""
    log = read_log(run_dir / "run.mcap")
    assert log.complete and len(log.state_raw) == len(log.state) > 100
    for k in (0, len(log.state_raw) // 2, len(log.state_raw) - 1):
        m = STATE_MESSAGE()
        m.ParseFromString(log.state_raw[k])
        assert log.state["x"][k] == m.x and list(log.state["e"][k]) == list(m.e)
    # log_time is simulated time, T0 = 5 ms apart
    assert np.all(np.diff(log.state_log_time) == 5_000_000)


def test_figures_and_animation(run_dir, tmp_path, capsys):
    rc, out, _err = _replay([str(run_dir / "run.mcap"), "-o", str(tmp_path), "--animate", "--frames", "8"], capsys)
    assert rc == 0
    for name in ("trajectory.png", "signals.png", "replay.gif"):
        assert (tmp_path / name).stat().st_size > 1000, name
    from PIL import Image

    with Image.open(tmp_path / "replay.gif") as im:
        assert 2 <= im.n_frames <= 8


def test_verify_exact_match(run_dir, capsys):
    rc, out, _ = _replay([str(run_dir / "run.mcap"), "--verify", "--no-figures"], capsys)
    assert rc == 0 and "EXACT MATCH" in out


def test_verify_detects_an_altered_payload(run_dir, tmp_path, capsys):
    """Change x of step 57 by one ulp in a copy: verify names that step and field."""
    k_bad = 57

    def alter(k, raw):
        if k != k_bad:
            return raw
        m = STATE_MESSAGE()
        m.ParseFromString(raw)
        m.x = math.nextafter(m.x, math.inf)
        return m.SerializeToString()

    bad = _rewrite(run_dir / "run.mcap", tmp_path / "altered.mcap", state_payload=alter)
    res = verify(read_log(bad))
    assert not res.match and res.step == k_bad and res.field == "x"
    rc, out, _ = _replay([str(bad), "--verify", "--no-figures"], capsys)
    assert rc == 1 and "step 57" in out and "field x" in out


def test_verify_of_a_stopped_run_compares_the_steps_it_logged(tmp_path, capsys):
    """A run that was stopped (a SIGINT, a cap: ``interrupted``) logged whole blocks up to its stop: its
    re-simulation stops at the same step, so an untouched log is an exact match (it was reported as a mismatch
    in length: the re-simulation ran one block further), and an altered one still mismatches."""
    d = tmp_path / "stopped"
    s = execute(_short_cfg(3), d, ["seed=3", "env.start=[0.0,2.0,0.0]", "env.goal=[0.5,2.0]"], step_cap=100)
    B = _short_cfg(3).log.flush_every
    assert s["status"] == "interrupted" and s["steps"] == 2 * B  # the first block end beyond 100 steps
    assert read_log(d / "run.mcap").result["status"] == "interrupted"
    rc, out, _ = _replay([str(d / "run.mcap"), "--verify", "--no-figures"], capsys)
    assert rc == 0 and f"EXACT MATCH: {2 * B} /state messages" in out and "stopped" in out

    def alter(k, raw):
        if k != 2 * B - 1:  # the last logged step
            return raw
        m = STATE_MESSAGE()
        m.ParseFromString(raw)
        m.v = math.nextafter(m.v, math.inf)
        return m.SerializeToString()

    res = verify(read_log(_rewrite(d / "run.mcap", tmp_path / "altered.mcap", state_payload=alter)))
    assert not res.match and res.step == 2 * B - 1 and res.field == "v"
    # its last block lost (the result record kept, which says 2 B steps): a mismatch in length, not a match of B
    res = verify(read_log(_rewrite(d / "run.mcap", tmp_path / "cut.mcap", state_payload=lambda k, raw: raw if k < B
                                   else None)))
    assert not res.match and res.code == 1 and "MISMATCH in length" in res.message and res.step == B
    # stopped before its first step (planning): nothing to compare, refused (exit 2), not a mismatch
    none = _rewrite(d / "run.mcap", tmp_path / "none.mcap", state_payload=lambda k, raw: None,
                    result={"status": "interrupted", "reason": "stop requested (signal)", "steps": "0"})
    rc, out, err = _replay([str(none), "--verify", "--no-figures"], capsys)
    assert rc == 2 and "stopped before its first step" in out + err and "MISMATCH" not in out + err


def test_verify_detects_a_changed_config(run_dir, tmp_path):
    """A log whose stored config differs (other seed → other disturbance draws) mismatches at step 0's field."""
    log = read_log(run_dir / "run.mcap")
    other = log.config_yaml.replace("seed: 3", "seed: 4")
    assert other != log.config_yaml
    res = verify(read_log(_rewrite(run_dir / "run.mcap", tmp_path / "seed4.mcap", config_yaml=other)))
    assert not res.match and res.field is not None


# -- untrusted logs -----------------------------------------------------------------------------------------------
def _bad_input(path, capsys, *extra):
    rc, out, err = _replay([str(path), "-o", str(Path(path).parent / "out"), *extra], capsys)
    assert rc == 2, (out, err)
    lines = [ln for ln in err.strip().splitlines() if ln]
    assert len(lines) == 1 and lines[0].startswith("navexp.replay: error:"), err
    assert "Traceback" not in err
    return lines[0]


def test_garbage_bytes(tmp_path, capsys):
    p = tmp_path / "garbage.mcap"
    p.write_bytes(np.random.default_rng(0).bytes(5000))
    assert "not an MCAP file" in _bad_input(p, capsys)


def test_missing_file(tmp_path, capsys):
    assert "cannot open" in _bad_input(tmp_path / "nope.mcap", capsys)


@pytest.mark.parametrize("frac", [0.1, 0.5, 0.97])
def test_truncated(run_dir, tmp_path, capsys, frac):
    data = (run_dir / "run.mcap").read_bytes()
    p = tmp_path / "trunc.mcap"
    p.write_bytes(data[:int(len(data) * frac)])
    msg = _bad_input(p, capsys, "--verify")
    assert "truncat" in msg


def test_flipped_bytes_in_chunks(run_dir, tmp_path, capsys):
    data = bytearray((run_dir / "run.mcap").read_bytes())
    rng = np.random.default_rng(1)
    for _ in range(10):  # every corruption must be caught, never crash
        d = bytearray(data)
        i = int(rng.integers(len(MAGIC) + 50, len(d) - 200))
        d[i:i + 8] = rng.bytes(8)
        p = tmp_path / "flip.mcap"
        p.write_bytes(bytes(d))
        rc = replay_main([str(p), "-o", str(tmp_path / "o"), "--verify", "--no-figures"])
        err = capsys.readouterr().err
        assert rc in (0, 1, 2) and "Traceback" not in err
        if rc == 2:
            assert len(err.strip().splitlines()) == 1


def test_huge_declared_lengths(tmp_path, capsys):
    header = struct.pack("<BQ", 0x01, 8) + struct.pack("<I", 0) + struct.pack("<I", 0)
    p = tmp_path / "huge_record.mcap"
    p.write_bytes(MAGIC + header + struct.pack("<BQ", 0x0C, 2**62) + b"x" * 100)
    assert "needs" in _bad_input(p, capsys)
    # a chunk that declares 1 TiB uncompressed
    comp = struct.pack("<I", 4) + b"zstd"
    body = struct.pack("<QQQI", 0, 0, 2**40, 0) + comp + struct.pack("<Q", 4) + b"\x00" * 4
    p2 = tmp_path / "huge_chunk.mcap"
    p2.write_bytes(MAGIC + header + struct.pack("<BQ", 0x06, len(body)) + body + MAGIC)
    assert "refusing" in _bad_input(p2, capsys)
    # a string that declares 4 GiB inside a metadata record
    body = struct.pack("<I", 0xFFFFFFF0) + b"abc"
    p3 = tmp_path / "huge_string.mcap"
    p3.write_bytes(MAGIC + header + struct.pack("<BQ", 0x0C, len(body)) + body + MAGIC)
    assert "needs" in _bad_input(p3, capsys)


def test_wrong_schema(run_dir, tmp_path, capsys):
    p = _rewrite(run_dir / "run.mcap", tmp_path / "name.mcap", schema=("foo.Bar", b"\x00\x01"))
    assert "expected navexp.State" in _bad_input(p, capsys)
    p = _rewrite(run_dir / "run.mcap", tmp_path / "junk.mcap", schema=("navexp.State", b"\xff\xff\xff\xff"))
    assert "not a valid protobuf descriptor" in _bad_input(p, capsys)
    # a well-formed navexp.State descriptor with a string field
    fds = state_file_descriptor_set()
    fds.file[0].message_type[0].field[1].type = 9  # TYPE_STRING
    p = _rewrite(run_dir / "run.mcap", tmp_path / "typed.mcap", schema=("navexp.State", fds.SerializeToString()))
    assert "not a double" in _bad_input(p, capsys)
    # right schema, payloads of garbage
    p = _rewrite(run_dir / "run.mcap", tmp_path / "payload.mcap", state_payload=lambda k, raw: b"\xff" * 7)
    assert "does not decode" in _bad_input(p, capsys)


@pytest.mark.parametrize("mutate, expect", [
    (lambda y: y + "\nbogus_key: 1\n", "bogus_key"),
    (lambda y: y.replace("seed: 3", "seed: three"), "seed"),
    (lambda y: y.replace("T0: 0.005", "T0: -1.0"), "env.T0"),
    (lambda y: "{{{ not yaml", "not valid YAML"),
    (lambda y: y.replace("seed: 3", "seed: !!python/object/apply:os.system ['touch PWNED']"), "not valid YAML"),
    (lambda y: y.replace("name: empty", "name: ${oc.env:HOME}"), "interpolations"),
    (lambda y: "a: &x [1, 2]\nb: *x\n", "anchors"),
    (lambda y: "- 1\n- 2\n", "expected a mapping"),
])
def test_hostile_config(run_dir, tmp_path, capsys, monkeypatch, mutate, expect):
    monkeypatch.chdir(tmp_path)
    log = read_log(run_dir / "run.mcap")
    text = mutate(log.config_yaml)
    assert text != log.config_yaml
    p = _rewrite(run_dir / "run.mcap", tmp_path / "cfg.mcap", config_yaml=text)
    msg = _bad_input(p, capsys, "--verify")
    assert expect in msg
    assert not (tmp_path / "PWNED").exists()


def test_parse_config_roundtrip(run_dir):
    """The stored config parses back to the config that produced the run."""
    cfg = parse_config(read_log(run_dir / "run.mcap").config_yaml)
    assert OmegaConf.to_container(OmegaConf.structured(cfg)) == OmegaConf.to_container(
        OmegaConf.structured(_short_cfg(3)))
    with pytest.raises(LogError):
        parse_config("x" * (5 * 2**20))


def test_cli_subprocess_no_traceback(tmp_path):
    p = tmp_path / "g.mcap"
    p.write_bytes(MAGIC + b"\x01" + b"\xff" * 30)
    r = subprocess.run([sys.executable, "-m", "navexp.replay", str(p)], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "Traceback" not in r.stderr and r.stderr.count("\n") == 1


def test_replay_scene_holds_the_generated_layout(tmp_path):
    """A run whose unknown obstacles come from env.layout: the replay's world (drawn in trajectory.png) has
    exactly the circles the summary says the episode placed, besides the configured ones."""
    from navexp.replay.replay import _scene

    cfg = OmegaConf.to_object(OmegaConf.merge(OmegaConf.structured(Config), {
        "env": {"start": [0.2, 1.0, 0.0], "goal": [1.8, 1.0], "obstacles": [], "layout": {"kind": "large", "seed": 4},
                "t_max_s": 1.0},
        "planner": {"name": "straight"}}))
    s = execute(cfg, tmp_path, ["env.layout.kind=large", "env.layout.seed=4"])
    placed = [c for o in s["layout"] for c in o["circles"]]
    assert placed
    _cfg, world = _scene(read_log(tmp_path / "run.mcap"))
    assert np.allclose(world.circles0, np.array(placed, float), rtol=0, atol=0)
    assert not world.known.any()
