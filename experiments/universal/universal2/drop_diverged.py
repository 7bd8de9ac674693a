"""The control fine-tune's split (experiments/universal/universal2/README.md, stage 3): a split
made with keep_diverged=true, less every sample in which a final loop diverged (what the
redraw rule would have left out), as a split of its own.

    python -m experiments.universal.universal2.drop_diverged SRC OUT

The rows kept are the source's, in order; the manifest is the source's with keep_diverged off,
the count and files of the rows kept, and the source and the number of samples left out.
"""

import sys
from pathlib import Path

import numpy as np

from esojax import data
from esojax.io import write_json


def main(src: str, out: str) -> None:
    record = data.manifest(src, "train")
    arrays = data.load(src, "train")
    finite = np.isfinite(arrays["criteria"]).all(axis=tuple(range(1, arrays["criteria"].ndim)))
    kept = int(finite.sum())
    split_dir = Path(out) / "train"
    split_dir.mkdir(parents=True, exist_ok=False)
    files = {
        name: data.write_concatenated(split_dir / f"{name}.npy", [np.asarray(a)[finite]])
        for name, a in arrays.items()
    }
    config = {k: v for k, v in record["config"].items() if k != "keep_diverged"} | {"n": kept}
    result = {
        **{k: v for k, v in record.items() if k not in ("diverged_kept", "shards")},
        "config": config,
        "count": kept,
        "files": files,
        "shards": [],
        "filtered_from": {"path": str(Path(src).absolute()), "samples_left_out": len(finite) - kept},
    }
    write_json(split_dir / "manifest.json", result)
    print(f"kept {kept} of {len(finite)} samples")


if __name__ == "__main__":
    main(*sys.argv[1:])
