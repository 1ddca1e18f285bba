"""Regenerate the test data in ``tests/data/`` and the example shipped in ``src/pilotmodel/data/``.

Run from the repository root: ``.venv/bin/python tests/data/make_data.py``.  Every file is a
deterministic function of the constants below (fixed seeds, the paper's model, pilotmodel's exact
simulation), written with six decimals, so a rerun reproduces the committed files to the last
digit on the same numpy/scipy and to rounding elsewhere.  See ``tests/data/README.md``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
ROOT = HERE.parents[1]
PACKAGE_DATA = ROOT / "src" / "pilotmodel" / "data"

#: The paper's pilot: Boril, Zaplatilek, Jalovecky, "Analog Filter Realization for Human-Machine
#: Interaction in Aerospace", eq. 1-2 and the coefficients printed below its Fig. 6.
PAPER_PARAMS = {"K": 0.7333, "T1": 0.7, "T2": 0.2, "T3": 1.3667, "tau": 0.66667}
PAPER_COEFFS = {"A1": 6.4286, "A2": 7.1429, "A3": 7.1587, "A4": 5.2381, "tau": 0.66667}


def _write_json(path: Path, obj: dict[str, float]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj, indent=1) + "\n", encoding="utf-8")


def _write_csv(path: Path, t: np.ndarray, u: np.ndarray, y: np.ndarray) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    lines = ["time,input,output"]
    lines += [f"{ti:.6g},{ui:.6f},{yi:.6f}" for ti, ui, yi in zip(t, u, y, strict=True)]
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")


def _response(t: np.ndarray, u: np.ndarray) -> np.ndarray:
    sys.path.insert(0, str(ROOT / "src"))
    from pilotmodel import PilotParams, simulate

    return np.asarray(simulate(PilotParams(**PAPER_PARAMS), t, u).y, dtype=float)


def circuit_recording() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """An altitude step and its recovery as the pilot sees it, 50 Hz, 30 s (input = deviation / 100 ft).

    The deviation jumps at 2 s and returns in a damped oscillation (the closed loop's), with a
    little low-pass measurement noise; the output is the paper's model's exact response.
    """
    rng = np.random.default_rng(20261218)
    t = np.round(np.arange(1501) * 0.02, 10)
    s = np.clip(t - 2.0, 0.0, None)
    u = np.where(t >= 2.0, -0.85 * np.exp(-s / 1.6) * np.cos(2 * np.pi * 0.32 * s), 0.0)
    noise = np.convolve(rng.normal(0.0, 0.004, t.size), np.ones(3) / 3, mode="same")
    u = np.round(u + noise, 6)
    return t, u, _response(t, u)


def step_trial() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A step trial of the paper's pilot: 100 ft drop at 2 s, a second disturbance at 22 s, 50 Hz, 40 s.

    Input = altitude deviation / 100 ft; output = yoke, the exact model response plus white noise
    at 30 dB SNR (noise std = RMS(clean output) / 10**(30/20)).
    """
    rng = np.random.default_rng(7)
    t = np.round(np.arange(2001) * 0.02, 10)
    s1 = np.clip(t - 2.0, 0.0, None)
    s2 = np.clip(t - 22.0, 0.0, None)
    u = np.where(t >= 2.0, -np.exp(-s1 / 4.0) * np.cos(2 * np.pi * 0.08 * s1), 0.0)
    u = u + np.where(t >= 22.0, 0.5 * np.exp(-s2 / 3.0), 0.0)
    u = np.round(u, 6)
    y = _response(t, u)
    y = y + rng.normal(0.0, np.sqrt(np.mean(y**2)) / 10 ** (30 / 20), t.size)
    return t, u, y


def main() -> int:
    _write_json(HERE / "circuits" / "model.json", PAPER_PARAMS)
    _write_json(HERE / "circuits" / "model_coeffs.json", PAPER_COEFFS)
    _write_csv(HERE / "circuits" / "recording.csv", *circuit_recording())
    _write_json(PACKAGE_DATA / "paper_model.json", PAPER_PARAMS)
    _write_csv(PACKAGE_DATA / "step_trial.csv", *step_trial())
    return 0


if __name__ == "__main__":
    sys.exit(main())
