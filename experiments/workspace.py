"""Thesis ch. 5 (Table 5.2, Fig. 5.3, 5.4, 5.6): data sets, classifiers chosen on validation, workspace maps.

    .venv/bin/python experiments/workspace.py --quick --out runs/workspace_quick
    .venv/bin/python experiments/workspace.py --out runs/workspace          # full size (GPU)
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from jaxclutter.utils.report import tqdm_progress
from jaxclutter.workspace.experiment import ExperimentConfig, run


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="small sizes (minutes on 2 CPU cores)")
    p.add_argument("--out", default="runs/workspace")
    args = p.parse_args(argv)
    cfg = ExperimentConfig.quick() if args.quick else ExperimentConfig()
    with tqdm_progress() as progress:
        m = run(cfg, Path(args.out), progress=progress)
    print(f"selected {m['selected']} on validation: uniform accuracy {m['uniform_test_accuracy']:.4f}, clean "
          f"enriched test {m['test_accuracy']:.4f} (macro recall {m['macro_recall']:.4f}), thesis protocol "
          f"{m['thesis_protocol_accuracy']:.4f}; areas {m['areas']['q0_pos rollouts']}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
