"""Automatic gaze-cue labels against the simulator's truth (issue 5's acceptance), and their speed.

Simulates a handover study (``--scale paper``: 15 sessions, 30 recordings; or reuses
``--raw``/``--dataset``), converts it without video images, runs ``label auto`` and compares
the labels with the true cue of every world frame:

* on the frames of the true handover segments (from the fixation of the cup to the release,
  the frames paper 000's Table I counts): target κ ≥ 0.85 and recall ≥ 0.8 for Cup, Face and
  Other's Hand;
* on the frames of the dataset's handover trials (the hotkey marks, pressed late);
* on every frame.

Speed: the labelling time against the recorded time it labels (baseline: the recordings' own
duration, so the ratio is "times faster than real time"), and against reading the streams it
needs (baseline measured in the same run). Writes the per-cue scores as CSV next to ``--out``.

    /work/venv/bin/python benchmarks/label_accuracy.py --scale paper --jobs 2
"""

from __future__ import annotations

import argparse
import csv
import shutil
import tempfile
import time
from pathlib import Path

from gazelog.annotate.auto import auto_label_dataset, session_scene_model
from gazelog.annotate.compare import Comparison, compare_sources
from gazelog.annotate.importing import import_labels
from gazelog.annotate.streams import read_gaze_rays, read_session_streams, read_world_frames
from gazelog.converters.study import convert_study
from gazelog.formats.reader import DatasetReader
from gazelog.simulate.handover import simulate_handover

KEY_CUES = ("cup", "face", "other_hand")


def _line(name: str, c: Comparison) -> str:
    p = c.pooled
    rec = ", ".join(f"{s.cue.display_name} {s.recall:.3f}" for s in p.per_cue if s.cue.value in KEY_CUES)
    return f"{name:<32} kappa {p.kappa:.3f}  agreement {p.observed:.3f}  frames {p.n:>6}  recall {rec}"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--scale", choices=("small", "paper"), default="paper")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--raw", type=Path, help="an already simulated study (skips the simulation)")
    ap.add_argument("--dataset", type=Path, help="its converted dataset (skips the conversion; copied, not changed)")
    ap.add_argument("--out", type=Path, default=Path("label_accuracy.csv"))
    args = ap.parse_args()
    with tempfile.TemporaryDirectory(prefix="gazelog-labels-") as tmp:
        raw = args.raw
        if raw is None:
            t = time.perf_counter()
            raw = simulate_handover(Path(tmp) / "raw", scale=args.scale, seed=args.seed, jobs=args.jobs).out
            print(f"simulated {args.scale} study in {time.perf_counter() - t:.0f} s")
        ds = Path(tmp) / "dataset"
        if args.dataset is not None:
            shutil.copytree(args.dataset, ds)
        else:
            t = time.perf_counter()
            convert_study(raw / "study.toml", ds, jobs=args.jobs, video="none")
            print(f"converted in {time.perf_counter() - t:.0f} s")
        t = time.perf_counter()
        with DatasetReader(ds) as reader:
            recorded_s = 0.0
            for info in reader.sessions:
                read_session_streams(reader, info)
                session_scene_model(reader, info)
                for p in info.participants:
                    rays = read_gaze_rays(reader, info, p)
                    read_world_frames(reader, info, p)
                    recorded_s += (int(rays.t_ns[-1]) - int(rays.t_ns[0])) / 1e9
        read_s = time.perf_counter() - t
        t = time.perf_counter()
        auto_label_dataset(ds)
        label_s = time.perf_counter() - t
        import_labels(ds, raw / "truth", source="truth")
        truth = raw / "truth"
        with DatasetReader(ds) as reader:
            results = {
                "true handover segments": compare_sources(
                    reader, "auto", "truth", truth_root=truth, actions=("handover",)
                ),
                "dataset handover trials": compare_sources(reader, "auto", "truth", actions=("handover",)),
                "all frames": compare_sources(reader, "auto", "truth"),
            }
    for name, c in results.items():
        print(_line(name, c))
    ho = results["true handover segments"].pooled
    recall = {s.cue.value: s.recall for s in ho.per_cue}
    ok = ho.kappa >= 0.85 and all(recall[c] >= 0.8 for c in KEY_CUES)
    verdict = "PASS" if ok else "MISS"
    print(f"acceptance (true handover segments: kappa >= 0.85, recall >= 0.8 for Cup, Face, Other's Hand): {verdict}")
    print(
        f"labelling {recorded_s:.0f} s of gaze took {label_s:.1f} s: {recorded_s / label_s:.0f}x real time "
        f"(baseline: the recorded duration); {label_s / read_s:.1f}x the time to read its input streams "
        f"({read_s:.1f} s, baseline measured in this run)"
    )
    with args.out.open("w", newline="") as f:
        w = csv.writer(f)
        w.writerow(["frames", "cue", "frames_auto", "frames_truth", "precision", "recall", "f1", "kappa"])
        for name, c in results.items():
            for s in c.pooled.per_cue:
                w.writerow([name, s.cue.value, s.support_a, s.support_b, s.precision, s.recall, s.f1, c.pooled.kappa])
    print(f"per-cue scores written to {args.out}")


if __name__ == "__main__":
    main()
