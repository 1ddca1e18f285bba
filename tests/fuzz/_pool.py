"""The inputs the fuzzing layer draws from: hostile and valid files, numbers and names.

Made once per test session in a temporary folder (``pool()``), small and deterministic
(fixed seeds), so a failing draw can be replayed from its printed command line.
"""

from __future__ import annotations

import functools
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from tests.conftest import PAPER_DICT as PAPER

#: Numbers as the command line receives them: ordinary, at the edges of the float range, non-finite.
FLOATS = ("0", "-0", "1", "-1", "0.5", "2", "3", "0.01", "100", "1e6", "1e-300", "-1e-300", "5e-324",
          "1e300", "-1e300", "1.7976931348623157e308", "1e-9", "nan", "inf", "-inf", "0.1", "0.66667")
#: Values every numeric option must refuse, or take without running long.
HOSTILE_FLOATS = ("nan", "inf", "-inf", "-1", "-1e300", "1e300", "1.7976931348623157e308")
HOSTILE_INTS = ("-1", "-5", "2147483648", "99999999999999999999")
INTS = ("0", "1", "2", "3", "-1", "-5", "5", "40", "1000", "1000000", "2147483648",
        "99999999999999999999")
NAMES = ("time", "input", "output", "e", "u", "t", "yoke", "", "nosuch", "x" * 300, "TIME", "out put",
         "a,b", "é", "\t")
FIXES = ("K=1", "tau=0", "tau=0.3", "T1=1e-300", "T2=1e300", "K=nan", "T3=inf", "x=1", "K", "=1",
         "tau=-1", "T1=abc", "K=1e308")
BOUNDS = ("T1=1e-300:1e300", "tau=0:1", "K=1:0", "T2=nan:1", "T1=0.1:10", "tau=0:0", "x=1:2", "K=a:b",
          "T3=-inf:inf", "tau=1e-9:1e9", "K", "T1=1:", "T1=1:2:3")
RANGES = ("-1:1", "0:0", "1:-1", "-1e308:1e308", "nan:1", "-inf:inf", "x", "-1e-300:1e-300", "5")
EVENTS = ("30:-50", "1e300:1", "nan:1", "-1:5", "10:1e300", "x", "5:0", "20:inf")


@dataclass(frozen=True)
class Pool:
    """Paths of the prepared inputs, by kind."""

    root: Path
    models: tuple[str, ...]
    recordings: tuple[str, ...]
    folders: tuple[str, ...]
    odd_targets: tuple[str, ...]
    results: tuple[str, ...]

    def fresh(self, name: str) -> Path:
        """A path that does not exist yet, for an output (inside a new folder of its own)."""
        d = Path(tempfile.mkdtemp(prefix="run.", dir=self.root))
        return d / name


def _write_json_text(p: Path, text: str) -> str:
    p.write_text(text)
    return str(p)


def _models(d: Path) -> list[str]:
    d.mkdir()
    out = []
    specs = {
        "paper": PAPER,
        "coeffs": {"A1": 6.4286, "A2": 7.1429, "A3": 7.1587, "A4": 5.2381, "tau": 0.66667},
        "complex": {"A1": 1.0, "A2": 4.0, "A3": 1.0, "A4": 2.0, "tau": 0.2},
        "k0": {**PAPER, "K": 0.0},
        "kneg": {**PAPER, "K": -2.0},
        "tau0": {**PAPER, "tau": 0.0},
        "tau_tiny": {**PAPER, "tau": 1e-30},
        "tau_denorm": {**PAPER, "tau": 4.9e-40},
        "tau_big": {**PAPER, "tau": 1e6},
        "T1_huge": {**PAPER, "T1": 1e300},
        "T_tiny": {**PAPER, "T1": 1e-300, "T2": 1e-300},
        "K_huge": {**PAPER, "K": 1e308},
        "A_huge": {"A1": 1e200, "A2": 1.0, "A3": 1.0, "A4": 1.0, "tau": 0.1},
        "double_pole": {"K": 1.0, "T1": 0.5, "T2": 0.5, "T3": 1.0, "tau": 0.2},
        "string_vals": {"K": "1", "T1": "x", "T2": 0.2, "T3": 1, "tau": 0},
        "bool_vals": {"K": True, "T1": 1, "T2": 0.2, "T3": 1, "tau": 0},
        "null_vals": {"K": None, "T1": 1, "T2": 0.2, "T3": 1, "tau": 0},
        "nested": {"params": PAPER},
        "missing": {"K": 1.0},
        "list": [1, 2, 3],
    }
    for name, obj in specs.items():
        out.append(_write_json_text(d / f"{name}.json", json.dumps(obj)))
    texts = {
        "int400": '{"K": 1' + "0" * 400 + ', "T1": 1, "T2": 0.2, "T3": 1, "tau": 0.1}',
        "int5000": '{"K": 1' + "0" * 5000 + ', "T1": 1, "T2": 0.2, "T3": 1, "tau": 0.1}',
        "deep": "[" * 100_000 + "]" * 100_000,
        "deep_obj": '{"a":' * 50_000 + "1" + "}" * 50_000,
        "nan_literal": '{"K": NaN, "T1": 1, "T2": 0.2, "T3": 1, "tau": 0.1}',
        "inf_literal": '{"K": 1, "T1": Infinity, "T2": 0.2, "T3": 1, "tau": 0.1}',
        "float_overflow": '{"K": 1e999, "T1": 1, "T2": 0.2, "T3": 1, "tau": 0.1}',
        "empty": "",
        "truncated": '{"K": 1, "T1": ',
        "utf16": "",
    }
    for name, text in texts.items():
        out.append(_write_json_text(d / f"{name}.json", text))
    (d / "utf16.json").write_bytes(json.dumps(PAPER).encode("utf-16"))
    (d / "binary.json").write_bytes(bytes(range(256)) * 4)
    out.append(str(d / "binary.json"))
    return out


def _csv(p: Path, cols: dict[str, np.ndarray], header: str | None = None) -> str:
    names = list(cols)
    mat = np.column_stack([cols[n] for n in names])
    lines = [header if header is not None else ",".join(names)]
    lines += [",".join(repr(float(x)) for x in row) for row in mat]
    p.write_text("\n".join(lines) + "\n")
    return str(p)


def _paper_response(t: np.ndarray, u: np.ndarray) -> np.ndarray:
    """The paper pilot's response by a plain ZOH recursion (the pool only needs plausible data)."""
    import warnings

    from scipy import signal

    num = [PAPER["K"] * PAPER["T3"], PAPER["K"]]
    den = np.polymul([PAPER["T1"], 1.0], [PAPER["T2"], 1.0])
    dt = float(t[1] - t[0])
    shift = round(PAPER["tau"] / dt)
    ud = np.concatenate([np.zeros(shift), u[: u.size - shift]])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # scipy's BadCoefficients on a leading zero: harmless here
        sys_d = signal.cont2discrete(signal.tf2ss(num, den), dt, method="zoh")
        _, y, _ = signal.dlsim((*sys_d[:4], dt), ud)
    return np.asarray(y).ravel()


def _recordings(d: Path) -> list[str]:
    d.mkdir()
    rng = np.random.default_rng(7)
    t = np.arange(0, 20, 0.05)
    step = np.where(t >= 2.0, 1.0, 0.0)
    y = _paper_response(t, step) + 0.01 * rng.standard_normal(t.size)
    out = [_csv(d / "step.csv", {"time": t, "input": step, "output": y})]
    tt = np.arange(0, 30, 0.02)
    e = sum(np.sin(2 * np.pi * k / 30 * tt + rng.uniform(0, 6)) for k in (2, 5, 11, 23, 47))
    uu = _paper_response(tt, e) + 0.05 * rng.standard_normal(tt.size)
    out.append(_csv(d / "track.csv", {"t": tt, "e": e, "u": uu}))
    for name, su, sy in (("out_x1e150", 1.0, 1e150), ("in_x1e155", 1e155, 1.0),
                         ("both_x1e-300", 1e-300, 1e-300), ("out_x1e-9", 1.0, 1e-9),
                         ("in_x1e308", 1e308, 1.0)):
        out.append(_csv(d / f"{name}.csv", {"time": t, "input": step * su, "output": y * sy}))
    out.append(_csv(d / "const.csv", {"time": t, "input": np.ones_like(t), "output": np.ones_like(t)}))
    out.append(_csv(d / "zeros.csv", {"time": t, "input": np.zeros_like(t), "output": np.zeros_like(t)}))
    out.append(_csv(d / "two_rows.csv", {"time": t[:2], "input": step[:2], "output": y[:2]}))
    out.append(_csv(d / "dt_huge.csv", {"time": t * 1e50, "input": step, "output": y}))
    out.append(_csv(d / "dt_tiny.csv", {"time": t * 1e-300, "input": step, "output": y}))
    out.append(_csv(d / "t_offset.csv", {"time": t + 1e17, "input": step, "output": y}))
    nan_y = y.copy()
    nan_y[50:60] = np.nan
    out.append(_csv(d / "nan_cells.csv", {"time": t, "input": step, "output": nan_y}))
    out.append(_csv(d / "dup_output.csv", {"time": t, "input": step, "output": y, "output2": y * 2},
                    header="time,input,output,output"))
    (d / "underscore.csv").write_text("time,input,output\n0,1_0,0\n0.05,1,0\n0.1,1,0.1\n")
    out.append(str(d / "underscore.csv"))
    (d / "empty.csv").write_text("")
    out.append(str(d / "empty.csv"))
    (d / "header_only.csv").write_text("time,input,output\n")
    out.append(str(d / "header_only.csv"))
    (d / "binary.csv").write_bytes(bytes(range(256)) * 8)
    out.append(str(d / "binary.csv"))
    (d / "long_line.csv").write_bytes(b"time,input,output\n" + b"1," * 600_000 + b"\n")
    out.append(str(d / "long_line.csv"))
    # X-Plane Data.txt and MAT files of the step trial
    from pilotmodel.io import write_xplane
    from pilotmodel.signals import Recording

    rec = Recording(t=t, u=-100.0 * step, y=y, input_unit="ft")
    write_xplane(d / "Data.txt", rec)
    out.append(str(d / "Data.txt"))
    try:
        import scipy.io

        scipy.io.savemat(d / "step.mat", {"time": t, "input": step, "output": y})
        out.append(str(d / "step.mat"))
        (d / "flipped.mat").write_bytes(_flip((d / "step.mat").read_bytes()))
        out.append(str(d / "flipped.mat"))
    except ImportError:  # pragma: no cover - scipy is a core dependency
        pass
    return out


def _flip(raw: bytes) -> bytes:
    b = bytearray(raw)
    b[len(b) // 2] ^= 0xFF
    return bytes(b)


@functools.lru_cache(maxsize=1)
def pool() -> Pool:
    """Build the pool (once per process)."""
    root = Path(tempfile.mkdtemp(prefix="pilotmodel-fuzz."))
    models = _models(root / "models")
    recs = _recordings(root / "recordings")
    empty = root / "empty_dir"
    empty.mkdir()
    fifo = root / "fifo"
    os.mkfifo(fifo)
    (root / "existing.txt").write_text("keep me\n")
    link = root / "link_to_existing"
    link.symlink_to(root / "existing.txt")
    results = root / "results.csv"
    results.write_text("file,pilot,status\na.csv,p1,ok\n")
    return Pool(
        root=root, models=tuple(models), recordings=tuple(recs),
        folders=(str(root / "recordings"), str(empty), str(root / "nosuch_dir")),
        odd_targets=(str(empty), str(fifo), "/dev/null", str(link), str(root / "existing.txt"),
                     str(root / "models" / "paper.json" / "x")),
        results=(str(results), str(root / "recordings" / "step.csv"), str(root / "nosuch.csv")),
    )
