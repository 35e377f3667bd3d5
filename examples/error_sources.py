"""Where does the tracking error come from? The same tracks on three versions of each sequence.

python examples/error_sources.py --algorithms h-cmaes,apf --seeds 3

===========  ====================================================================================
masks        what the fitness compares the model with
===========  ====================================================================================
``bgs``      the suite's masks: background subtraction of the rendered images (holes, noise,
             shadows), what every benchmark uses
``ideal``    the exact silhouettes of the recorded subject (the skinned mesh): no mask noise,
             but the tracking model's rigid parts still differ from the skin
``model``    the tracking model's own silhouettes at the true pose (fast backend): the fitness
             is exactly 0 at the truth, so the error left is the search's alone
===========  ====================================================================================

``bgs − ideal`` is what the mask noise costs, ``ideal − model`` what the model's shape costs,
``model`` what the optimizer cannot find with its budget. ``hold`` is the error of not tracking.
"""

from __future__ import annotations

import argparse

import numpy as np

from mocap_gym.datasets.sequence import ArraySequence
from mocap_gym.datasets.suites import get_sequence, sequence_names
from mocap_gym.datasets.synthetic.recording import load_ideal_masks, mask_quality
from mocap_gym.problem import SequenceProblem
from mocap_gym.rendering import make_renderer
from mocap_gym.tracking.tracker import hold_baseline, track

MASKS = ("bgs", "ideal", "model")


def mask_versions(seq, frames: int, layout: str) -> dict[str, np.ndarray]:
    """The (T, V, H, W) masks of the three versions of ``seq``'s first ``frames`` frames."""
    t = range(min(frames, len(seq)))
    body = SequenceProblem(seq, layout=layout).body
    return {
        "bgs": np.stack([seq.masks(i) for i in t]),
        "ideal": np.stack([load_ideal_masks(seq, i) for i in t]),
        "model": make_renderer("fast", seq.rig, body).render(seq.poses[: len(t)]),
    }


def main(argv: list[str] | None = None) -> list[dict]:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--sequences", default="builtin-small", help="a suite or names, commas")
    parser.add_argument("--algorithms", default="h-cmaes,apf")
    parser.add_argument("--layout", default="39")
    parser.add_argument("--budget", type=int, default=500, help="evaluations per frame")
    parser.add_argument("--frames", type=int, default=10, help="first frames of each sequence")
    parser.add_argument("--seeds", type=int, default=3)
    args = parser.parse_args(argv)
    names = (
        sequence_names(args.sequences) if "/" not in args.sequences else args.sequences.split(",")
    )
    algorithms = args.algorithms.split(",")
    rows = []
    for name in names:
        seq = get_sequence(name)
        versions = mask_versions(seq, args.frames, args.layout)
        n = len(versions["bgs"])
        iou = float(mask_quality(versions["bgs"], versions["ideal"])["iou"].mean())
        hold = float(np.nanmean(hold_baseline(seq, args.layout, frames=slice(0, n))))
        print(f"{name}: {n} frames, hold {hold:.1f} mm, mask IoU bgs vs ideal {iou:.3f}")
        for label in MASKS:
            version = ArraySequence(
                name, seq.rig, versions[label], seq.markers[:n], fps=seq.fps,
                poses=seq.poses[:n], subject=seq.subject,
            )  # fmt: skip
            for alg in algorithms:
                err = [
                    track(version, alg, budget=args.budget, layout=args.layout, seed=s)
                    for s in range(args.seeds)
                ]
                e = float(np.mean([r.mean_error_mm for r in err]))
                rows.append({"sequence": name, "algorithm": alg, "masks": label, "error_mm": e})
                print(f"  {alg:>10} {label:>5} masks: mean error {e:6.1f} mm")
    print("\nmean error (mm) over sequences and seeds:")
    print(f"{'algorithm':>10} " + " ".join(f"{m:>7}" for m in MASKS))
    for alg in algorithms:
        means = [np.mean([r["error_mm"] for r in rows if r["algorithm"] == alg and r["masks"] == m])
                 for m in MASKS]  # fmt: skip
        print(f"{alg:>10} " + " ".join(f"{v:7.1f}" for v in means))
    return rows


if __name__ == "__main__":
    main()
