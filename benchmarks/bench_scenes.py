"""learn-hyper at the paper's size on a scene of two obstacles with the field at four control points,
against the paper's one point obstacle at the hand (issue 23: at most 3x), in-process.

    .venv/bin/python benchmarks/bench_scenes.py [--repeats 5]

Needs runs/icub_transport/cdmp.h5 (`make reproduce` or `lamic run --until train-cdmp`): both
stages learn on that one DMP. The scene is configs/icub_two_obstacles.yaml's (the paper's obstacle
and a 3 cm sphere, k = 10 /m, the hand, elbow, mid-forearm and palm). The two stages alternate call
by call after a warm-up of each, and the row that counts is the median of the per-pair ratios: this
machine is shared, and only a ratio measured side by side says what the scene costs.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))

from pipeline.config import load_config  # noqa: E402
from pipeline.stages.arm import learn_hyper  # noqa: E402
from pipeline.store import Artifact  # noqa: E402

sys.path.insert(0, str(REPO / "benchmarks"))
from bench_weightings import paired  # noqa: E402  the same side-by-side timing


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    cdmp = Artifact(REPO / "runs" / "icub_transport" / "cdmp.h5", "train-cdmp")
    scene = load_config(REPO / "configs" / "icub_two_obstacles.yaml")
    point = load_config(REPO / "configs" / "icub_transport.yaml")
    obstacles = [o.model_dump(mode="json") for o in scene.scene]
    two = load_config(REPO / "configs" / "icub_transport.yaml", [
        "obstacle=null", f"obstacles={obstacles}".replace("'", '"'), "train_cdmp.control_points=null",
        f"train_cdmp.fields.fajen.falloff={scene.train_cdmp.fields.fajen.falloff}"])

    def stage(config):
        return lambda: learn_hyper.run(config, {"train-cdmp": cdmp}, np.random.default_rng(0), Path(tempfile.gettempdir()))

    single, scene_median, ratio = paired(stage(point), stage(two), args.repeats)  # warm-up of each first
    print("| row | median (s) |\n|---|---|")
    print(f"| learn-hyper, paper size, 1 point obstacle, field at the hand | {single:.2f} |")
    print(f"| learn-hyper, paper size, 2 obstacles (one of radius 3 cm), field at 4 control points, k = 10 /m | {scene_median:.2f} |")
    print(f"| median per-pair ratio, scene / point ({args.repeats} pairs) | {ratio:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
