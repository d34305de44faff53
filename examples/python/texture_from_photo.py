# %% [markdown]
# # A procedural texture from a photo, in Python
#
# Analyse a photo with pistex, look at the photo and its procedural texture side by side, and save
# a tileable 4096² PNG. Run it as a script (`python examples/python/texture_from_photo.py`) or cell
# by cell in Jupyter or VS Code (`# %%` cells). Needs `pip install ./crates/pistex-py matplotlib`.

# %%
import argparse
import pathlib

import matplotlib

import numpy as np

import pistex

ROOT = pathlib.Path(__file__).resolve().parents[2]
parser = argparse.ArgumentParser(description=__doc__)
parser.add_argument("photo", nargs="?", default=ROOT / "testdata" / "rock_nexuiz.png")
parser.add_argument("--size", type=int, default=4096, help="edge of the tileable PNG (multiple of 64)")
parser.add_argument("--out", default="rock-tileable.png")
parser.add_argument("--show", action="store_true", help="open a window instead of saving the figure")
args, _ = parser.parse_known_args()  # tolerate a notebook kernel's own arguments
if not args.show:
    matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402  (after choosing the backend)

# %% Analyse: the photo becomes a model of a few hundred numbers.
texture = pistex.analyze(args.photo, seed=7)
print(texture)

# %% Photo and texture side by side; the texture is rendered at twice the photo's extent.
photo = plt.imread(args.photo)
w, h = texture.example_size
render = texture.render(2 * w, 2 * h)
fig, axes = plt.subplots(1, 2, figsize=(10, 5))
for ax, image, title in [(axes[0], photo, "photo"), (axes[1], render, "procedural (2× the extent)")]:
    ax.imshow(np.clip(image, 0, 1))
    ax.set_title(title)
    ax.axis("off")
fig.tight_layout()
if args.show:
    plt.show()
else:
    fig.savefig(pathlib.Path(args.out).with_suffix(".comparison.png"), dpi=100)

# %% A tileable image: it repeats without a seam (width and height multiples of 64).
tile = texture.render(args.size, args.size, tileable=True)
pixels = (np.clip(tile, 0, 1) * 255 + 0.5).astype(np.uint8)
plt.imsave(args.out, pixels)
print(f"wrote {args.out} ({args.size}x{args.size}, tileable)")

# %% The model file, to render it again later (`pistex.load`) or with the CLI (`pistex render`).
texture.save(pathlib.Path(args.out).with_suffix(".pistex.json"))
