"""The flame in its sprite, baked through the command line as a user would: never cut by the sprite's
border at any size, fading as it cools before the top, and alive.

* **Never cut.** ``bake-flame --width W --height H`` with every other option at its default: in every frame, for
  both models, alpha on the outer row and column is at most EDGE_MAX. The flame's lengths are given at its
  design size (128 x 256) and scaled to fit the sprite asked for (``FlameParams.resolved``), and ``edge_fade``
  fades whatever still reaches the border.
* **Fades, not faded.** The fade must not be what hides the top: with ``--edge-fade 0`` the top row stays at
  most EDGE_MAX too (the classic flame's heat decays by ``life`` as it rises, the LBM's by its cooling).
* **Alive.** At the defaults (128 x 256, 48 frames) the classic flame's per-pixel alpha standard deviation,
  averaged where the mean alpha exceeds 0.1, is at least LIVE_MIN. Listing 1 as written (``--sway 0``) is
  recorded too: it stays below, a nearly steady blob (measured 0.0097), which is why sway is on by default.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from ldrm_addon.imageio import read_image

pytest.importorskip("OpenImageIO")

ROOT = Path(__file__).resolve().parents[2]
EDGE_MAX = 0.02      # alpha on the sprite's outer row and column, at most
LIVE_MIN = 0.02      # per-pixel alpha std where the mean alpha > 0.1, at least
FRAMES = 48
# (model, width, height): None keeps the default size (128 x 256). The LBM costs ~0.1 s per frame at 48 x 96
# on two cores, so its sizes stay small.
# The largest LBM lattice (4 s a test) runs where numpy is 2.x (Blender 5.2 and later); on Blender 4.5's numpy
# 1.26 the 32 x 64 and 64 x 48 lattices run the same code.
ON_NUMPY_2 = pytest.mark.skipif(np.lib.NumpyVersion(np.__version__) < "2.0.0",
                                reason="the largest LBM lattice runs on numpy 2.x; the smaller ones cover 1.26")
LBM_LARGEST = pytest.param("lbm", 48, 96, marks=ON_NUMPY_2)
SIZES = [("classic", None, None), ("classic", 48, 96), ("classic", 32, 64), ("classic", 96, 48),
         ("classic", 64, 64), ("classic", 256, 512), LBM_LARGEST, ("lbm", 32, 64), ("lbm", 64, 48)]


def bake(tmp_path, model, width=None, height=None, *extra, frames=FRAMES):
    out = tmp_path / f"{model}_{width}x{height}"
    args = ["bake-flame", "--out", out, "--frames", f"1-{frames}", "--model", model, "--quiet", *extra]
    if width is not None:
        args += ["--width", width, "--height", height]
    r = subprocess.run([sys.executable, "-m", "ldrm_addon", *map(str, args)], cwd=ROOT, capture_output=True,
                       text=True, timeout=600)
    assert r.returncode == 0, r.stderr
    return np.array([read_image(out / f"flame_{f:04d}.exr")[..., 3] for f in range(1, frames + 1)],
                    dtype=np.float64)


def border(alpha):
    """Largest alpha on each border over all frames: top, bottom, left, right."""
    return {"top": alpha[:, 0].max(), "bottom": alpha[:, -1].max(), "left": alpha[:, :, 0].max(),
            "right": alpha[:, :, -1].max()}


@pytest.mark.parametrize("model,width,height", SIZES)
def test_the_flame_is_never_cut_by_its_sprite(tmp_path, model, width, height):
    alpha = bake(tmp_path, model, width, height)
    edges = border(alpha)
    inside = alpha.max()
    print(f"{model} {width or 128}x{height or 256}: border alpha "
          + ", ".join(f"{k} {v:.4f}" for k, v in edges.items()) + f"; peak {inside:.2f}")
    assert max(edges.values()) <= EDGE_MAX
    assert inside > 0.9                       # there is a flame, and it is not faded away


@pytest.mark.parametrize("model,width,height", [("classic", None, None), ("classic", 48, 96), ("classic", 32, 64),
                                                LBM_LARGEST, ("lbm", 32, 64)])
def test_the_flame_fades_before_the_top_by_itself(tmp_path, model, width, height):
    alpha = bake(tmp_path, model, width, height, "--edge-fade", 0)
    top = alpha[:, 0].max()
    print(f"{model} {width or 128}x{height or 256}, no edge fade: top row alpha {top:.4f}")
    assert top <= EDGE_MAX


def _liveliness(alpha):
    mean, std = alpha.mean(axis=0), alpha.std(axis=0)
    return float(std[mean > 0.1].mean())


def test_the_classic_flame_is_alive_at_its_defaults(tmp_path):
    live = _liveliness(bake(tmp_path, "classic"))
    listing = _liveliness(bake(tmp_path / "listing", "classic", None, None, "--sway", 0))
    print(f"classic defaults: per-pixel alpha std {live:.4f} (>= {LIVE_MIN}); Listing 1 as written "
          f"(sway 0): {listing:.4f}")
    assert live >= LIVE_MIN
    assert listing < live / 2  # the sway is what moves it


@pytest.mark.parametrize("width,height", [(48, 96), (32, 64)])
def test_the_classic_flame_is_alive_at_other_sizes(tmp_path, width, height):
    live = _liveliness(bake(tmp_path, "classic", width, height))
    print(f"classic {width}x{height}: per-pixel alpha std {live:.4f}")
    assert live >= LIVE_MIN


@pytest.mark.parametrize("key", ["torch", "candle", "fireplace", "magic"])
def test_the_classic_presets_fit_their_own_sprites_by_themselves(key):
    """Each classic fire preset's flame fades before every border of its sprite with the edge fade off (the
    campfire's LBM costs too much here; its sample render shows it)."""
    from ldrm_addon.flame import FlameSequence
    from ldrm_addon.presets import get

    p = get(key).flame_params(loop=False, edge_fade=0.0)
    seq = FlameSequence(p)
    alpha = np.clip(np.array([seq.heat(f) for f in range(1, FRAMES + 1)]) * p.alpha_gain, 0.0, 1.0)
    edges = border(alpha)
    print(f"{key} {p.width}x{p.height}, no edge fade: " + ", ".join(f"{k} {v:.4f}" for k, v in edges.items())
          + f"; alive {_liveliness(alpha):.4f}")
    assert max(edges.values()) <= EDGE_MAX
    assert _liveliness(alpha) >= LIVE_MIN


@pytest.mark.parametrize("model,width,height", [("classic", 8, 16), ("lbm", 8, 8), ("lbm", 16, 32)])
def test_tiny_sprites_bake_and_stay_uncut(tmp_path, model, width, height):
    """The smallest sprites the options allow bake too (the LBM's sponge thins to fit), uncut."""
    alpha = bake(tmp_path, model, width, height, frames=4)
    assert max(border(alpha).values()) <= EDGE_MAX and alpha.max() > 0.0
