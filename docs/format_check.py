#!/usr/bin/env python3
"""Independent evaluator of the pistex model file (docs/FORMAT.md, formats 1 to 4).

Written from docs/FORMAT.md alone (no pistex source), numpy and the standard library only; it reads
the leakage table that FORMAT.md §7c names (data, not code) for files without `weights_3d`. Its
first version showed FORMAT.md §7 lacking two facts (the blended 3D corners' depth shift and the
f32 form of the 3D skew); its extension to every output path showed the refit of the 3D gains, the
gradients of normal maps, the quantisation of PNGs and pistex's f32 order of operations missing,
all now in FORMAT.md (§5 "Precision", §7c, §7d, §7e).

Measured against `pistex render` (tests `an_independent_evaluator_renders_what_pistex_renders` and
`…_of_materials`): photos' 2D renders (scale 1, far from the origin, zoomed in, zoomed out with
and without anti-aliasing), slices (with `weights_3d` and refitted), maps of materials with and
without band coherence, and normal maps of photos and materials are equal to the bit (0 pixels
off in 8- and 16-bit PNGs, EXR values equal) at 32–128 px, near the origin and at 10⁹–10¹²: it
follows the f32 orders of FORMAT.md §5, §2d and §7d "Precision" and the f64 coordinates with
their super-cell splits of §4 "Splitting" and §7.

Format 4 (FORMAT.md §9, the structure layer): it decodes the embedded 16-bit PNG itself (zlib and
struct; refusing damaged, truncated and oversized images), builds the mips and adds the layer to 2D
renders, zoomed in and out, with and without anti-aliasing, at any origin; slices ignore the layer
(§9 "Solid texture"), and to normal maps (§9 "Gradients").
Measured against `pistex render` (test `…_of_structured_models`, and gravel, pebbles, rock and
brick at 40–96 px, scale 1, 0.5, 0.37, 0.3, 0.13, 0.05, 0.02, 0.01 and 3, origins up to 4·10¹²,
flips on and off, normal maps included): equal to the bit. A structured material's detail (§9
"Materials": one PNG per three decorrelated channels) too: bark's albedo, height and normal map at
scale 1 and 0.3, origins up to 10⁹ (test `…_of_materials`), equal to the bit.

Usage:
    format_check.py MODEL.pistex.json [-o OUT.npy] [--size W|WxH] [--origin X,Y]
                    [--scale S] [--z Z] [--no-aa] [--map NAME|normal]
                    [--normal-strength K] [--normal-convention opengl|directx]
                    [--with-normal] [--compare REF.npy|REF.exr|REF.png [--tol 1e-6] [--share 0.001]]

Renders what `pistex render MODEL -o OUT ...` renders: a float32 array (H, W, 3), RGB; with --map,
the map's channels (or the normal map as (n + 1)/2) of `pistex render --maps NAME`; --with-normal:
of `pistex render --maps NAME,normal` (FORMAT.md §7d "Precision"). With --compare
the render is compared with REF: values (.npy, .exr) within tol; a PNG's samples (8 or 16 bits,
quantised as FORMAT.md §7e) equal except 1 LSB on at most `share` of the pixels. Exit status 0 if
they agree, 1 otherwise, 2 for unreadable inputs, 3 where FORMAT.md leaves the result to the
implementation (the refit of §7c outside the shipped table).

Section references (§) are to docs/FORMAT.md.
"""

import argparse
import base64
import binascii
import json
import math
import os
import struct
import sys
import zlib

import numpy as np

F32 = np.float32
U64 = np.uint64
U32 = np.uint32
MASK64 = (1 << 64) - 1

# §1 constants
GOLDEN = 0x9E3779B97F4A7C15
STREAM_MUL = 0xD6E8FEB86659FD93
MIX1 = 0xBF58476D1CE4E5B9
MIX2 = 0x94D049BB133111EB
STREAM_2D, STREAM_3D, STREAM_OFFSETS = 1, 2, 0x1000

# §4 constants
PHI = F32(0.2597)
EXACT_LIMIT = F32(2.0 ** 24)
# §4 "Splitting": super-cells of G blending cells; the steps of x and y (2D) and of each 3D axis
SUPER_CELL = 1024
STEP_X = 16.0 * SUPER_CELL                  # 16·G coefficients
STEP_Y_HALF = 8.0 * SUPER_CELL              # y moves by multiples of 8·G/c
STEP_3D = 48.0 * SUPER_CELL                 # 48·G coefficients per 3D axis
C_SKEW = float(F32(0.57735026))             # c: the skew's f32 1/√3, widened to f64
MAX_EVAL_COORDINATE = 2.0 ** 52             # §4 "Pixels": coordinates are limited to ±2^52
# §4b constants
BLEND_CELL = F32(16.0)
INV_SQRT3 = F32(0.57735026)
TWO_OVER_SQRT3 = F32(1.1547005)
ONE_THIRD = F32(1.0 / 3.0)       # §7 3D skew

# §2 analysis taps a[-16..=15] and synthesis taps p[-2..=1]
A_TAPS = [0.000334, -0.001528, 0.000410, 0.003545, -0.000938, -0.008233, 0.002172, 0.019120,
          -0.005040, -0.044412, 0.011655, 0.103311, -0.025936, -0.243780, 0.033979, 0.655340,
          0.655340, 0.033979, -0.243780, -0.025936, 0.103311, 0.011655, -0.044412, -0.005040,
          0.019120, 0.002172, -0.008233, -0.000938, 0.003546, 0.000410, -0.001528, 0.000334]
# §2 σ_N² kernel K(lag), lag = -2..2
K_LAG = np.array([1.0, 26.0, 66.0, 26.0, 1.0]) / 120.0
# §7 phase-gain kernels X_0, X_1 for d = -2..2
X0 = np.array([0.0, 0.25, 0.5, 0.25, 0.0])
X1 = np.array([0.25, -1.0, 1.5, -1.0, 0.25])


class FormatError(Exception):
    pass


# ---------------------------------------------------------------------------------------------
# Fields (the model file)
# ---------------------------------------------------------------------------------------------

def _f32(v, what):
    """'All real numbers are read as IEEE f32.'"""
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise FormatError(f"{what}: not a number")
    with np.errstate(over="ignore"):              # beyond the f32 range: inf, rejected below
        x = F32(v)
    if not np.isfinite(x):
        raise FormatError(f"{what}: not finite")
    return x


def _int(v, what):
    if isinstance(v, bool) or not isinstance(v, int):
        raise FormatError(f"{what}: not an integer")
    return v


def _keys(obj, allowed, required, what):
    if not isinstance(obj, dict):
        raise FormatError(f"{what}: not an object")
    for k in obj:
        if k not in allowed:
            raise FormatError(f"{what}: unknown field {k!r}")
    for k in required:
        if k not in obj:
            raise FormatError(f"{what}: missing field {k!r}")


def load_model(path):
    """Fields table: parse and validate a model file of formats 1 to 4."""
    with open(path, "rb") as fh:
        doc = json.loads(fh.read().decode("utf-8"))
    top = {"format", "seed", "tile_size", "tile_size_3d", "tiling", "noise", "example_size",
           "channels", "rgb_range", "solid", "anisotropy", "maps", "band_coherence", "normal_map",
           "structure"}
    _keys(doc, top, ["format", "seed", "tile_size", "tile_size_3d", "tiling", "example_size",
                     "channels"], "model")
    fmt = _int(doc["format"], "format")
    if fmt not in (1, 2, 3, 4):
        raise FormatError(f"format {fmt} not known")
    if (fmt == 4) != ("structure" in doc):
        raise FormatError("structure: format 4 has a structure layer, other formats none")
    seed = _int(doc["seed"], "seed")
    if not 0 <= seed <= MASK64:
        raise FormatError("seed: not a 64-bit unsigned integer")
    n = _int(doc["tile_size"], "tile_size")
    n3 = _int(doc["tile_size_3d"], "tile_size_3d")
    if n % 2 or not 8 <= n <= 2048:
        raise FormatError("tile_size: must be even, 8..=2048")
    if n3 % 2 or not 8 <= n3 <= 256:
        raise FormatError("tile_size_3d: must be even, 8..=256")
    tiling = doc["tiling"]                            # required (Fields)
    if tiling not in ("blend", "periodic"):
        raise FormatError("tiling: must be 'blend' or 'periodic'")
    noise = doc.get("noise", "cook-derose")
    if noise not in ("cook-derose", "isotropic"):
        raise FormatError("noise: must be 'cook-derose' or 'isotropic'")
    if fmt == 1 and noise != "cook-derose":
        raise FormatError("noise: format 1 has only Cook–DeRose tiles")
    es = doc["example_size"]
    if not (isinstance(es, list) and len(es) == 2):
        raise FormatError("example_size: must be [width, height]")
    example_size = (_int(es[0], "example_size"), _int(es[1], "example_size"))
    maps = None
    if "maps" in doc:                                  # §2d
        if fmt not in (3, 4) or "rgb_range" in doc:
            raise FormatError("maps: needs format 3 (4 with a structure layer) and no rgb_range")
        maps = []
        for m in doc["maps"]:
            _keys(m, {"name", "channels", "range"}, ["name", "channels", "range"], "maps[]")
            k = _int(m["channels"], "maps[].channels")
            if k not in (1, 3):
                raise FormatError("maps[].channels: 1 or 3")
            lo = [_f32(v, "maps[].range") for v in m["range"][0]]
            hi = [_f32(v, "maps[].range") for v in m["range"][1]]
            if len(lo) != k or len(hi) != k:
                raise FormatError("maps[].range: one [min, max] pair per channel")
            maps.append(dict(name=m["name"], channels=k, lo=lo, hi=hi))
        if not 1 <= len(maps) <= 8 or len({m["name"] for m in maps}) != len(maps):
            raise FormatError("maps: 1..=8 entries with distinct names")
    elif fmt == 3:
        raise FormatError("format 3 needs maps")
    outputs = 3 if maps is None else sum(m["channels"] for m in maps)
    chans = doc["channels"]
    if not isinstance(chans, list) or (maps is None and len(chans) not in (1, 3)) \
            or not 1 <= len(chans) <= 16:
        raise FormatError("channels: must have 1 or 3 entries (with maps, 1..=16)")
    channels = []
    for c, ch in enumerate(chans):
        what = f"channels[{c}]"
        _keys(ch, {"axis", "weights", "transfer", "weights_3d", "sigma", "range"},
              ["axis", "weights", "transfer"], what)
        axis = np.array([_f32(v, what + ".axis") for v in ch["axis"]], dtype=F32)
        if axis.shape != (outputs,):
            raise FormatError(what + f".axis: must have {outputs} entries")
        w = np.array([_f32(v, what + ".weights") for v in ch["weights"]], dtype=F32)
        if not 1 <= len(w) <= 16 or np.any(w < 0) or np.any(w > 1e6):
            raise FormatError(what + ".weights: 1..=16 entries in 0..=1e6")
        tr = ch["transfer"]
        if not isinstance(tr, dict) or len(tr) != 1:
            raise FormatError(what + ".transfer: must be {quantiles} or {gaussian}")
        if "quantiles" in tr:
            q = np.array([_f32(v, what + ".quantiles") for v in tr["quantiles"]], dtype=F32)
            if not 2 <= len(q) <= 64 or np.any(np.diff(q) < 0):
                raise FormatError(what + ".quantiles: 2..=64 non-decreasing values")
            transfer = ("quantiles", q)
        elif "gaussian" in tr:
            _keys(tr["gaussian"], {"mean"}, ["mean"], what + ".gaussian")
            transfer = ("gaussian", _f32(tr["gaussian"]["mean"], what + ".mean"))
        else:
            raise FormatError(what + ".transfer: must be {quantiles} or {gaussian}")
        w3 = None
        if "weights_3d" in ch:
            w3 = np.array([_f32(v, what + ".weights_3d") for v in ch["weights_3d"]], dtype=F32)
            if len(w3) != len(w) or np.any(w3 < 0) or np.any(w3 > 1e6):
                raise FormatError(what + ".weights_3d: as many as weights, in 0..=1e6")
        sigma = None
        if "sigma" in ch:
            sigma = _f32(ch["sigma"], what + ".sigma")
            if not sigma > 0 or float(np.max(w)) / float(sigma) > 1e6:
                raise FormatError(what + ".sigma: must be > 0 with max(weights)/sigma <= 1e6")
        rng = None
        if "range" in ch:
            rng = [_f32(v, what + ".range") for v in ch["range"]]
            if len(rng) != 2 or rng[0] > rng[1] or max(abs(rng[0]), abs(rng[1])) > 1e6:
                raise FormatError(what + ".range: must be [min, max] within ±1e6")
        channels.append(dict(axis=axis, weights=w, transfer=transfer, weights_3d=w3,
                             sigma=sigma, range=rng))
    rgb_range = None
    if "rgb_range" in doc:
        rr = doc["rgb_range"]
        rgb_range = np.array([[_f32(v, "rgb_range") for v in rr[0]],
                              [_f32(v, "rgb_range") for v in rr[1]]], dtype=F32)
        if (rgb_range.shape != (2, 3) or np.any(rgb_range[0] > rgb_range[1])
                or np.any(np.abs(rgb_range) > 1e6)):
            raise FormatError("rgb_range: must be [[min ×3], [max ×3]]")
    solid = doc.get("solid", {})
    _keys(solid, {"phase_gain", "tiling", "refit"}, [], "solid")
    phase_gain = solid.get("phase_gain", False)
    solid_tiling = solid.get("tiling", "periodic")
    refit = solid.get("refit", 1)
    if not isinstance(phase_gain, bool) or solid_tiling not in ("blend", "periodic"):
        raise FormatError("solid: phase_gain bool, tiling 'blend' or 'periodic'")
    if refit not in (1, 2) or isinstance(refit, bool):
        raise FormatError("solid: refit 1 or 2")
    anisotropy = None
    if "anisotropy" in doc:
        an = doc["anisotropy"]
        _keys(an, {"bands"}, ["bands"], "anisotropy")
        if noise != "isotropic":
            raise FormatError("anisotropy: needs \"noise\": \"isotropic\"")
        bands = an["bands"]
        nb = max(len(ch["weights"]) for ch in channels)
        if not isinstance(bands, list) or len(bands) > nb:
            raise FormatError(f"anisotropy.bands: at most one list per band ({nb})")
        anisotropy = []
        for i, lst in enumerate(bands):
            what = f"anisotropy.bands[{i}]"
            if not isinstance(lst, list):
                raise FormatError(what + ": not a list")
            pr = np.array([_f32(v, what) for v in lst], dtype=F32)
            if len(pr) % 2 or len(pr) > 32:
                raise FormatError(what + ": must have an even length <= 32")
            if float(np.sum(np.abs(pr.astype(np.float64)))) > 24:
                raise FormatError(what + ": Σ |a_k| + |b_k| must be <= 24")
            anisotropy.append(pr)
    coherence = None
    if "band_coherence" in doc:                        # §2d item 2
        if maps is None:
            raise FormatError("band_coherence: needs maps")
        cc = len(channels)
        coherence = []
        for lst in doc["band_coherence"]:
            lv = [_f32(v, "band_coherence") for v in lst]
            if len(lv) != cc * (cc + 1) // 2:
                raise FormatError("band_coherence: C(C+1)/2 numbers per band")
            full = np.zeros((cc, cc), dtype=F32)
            for c in range(cc):
                full[c, :c + 1] = lv[c * (c + 1) // 2:c * (c + 1) // 2 + c + 1]
            coherence.append(full)
    normal_map = None
    if "normal_map" in doc:                            # §2d item 4
        nm = doc["normal_map"]
        _keys(nm, {"strength", "convention", "correlation"}, ["strength", "convention"],
              "normal_map")
        if maps is None or nm["convention"] not in ("opengl", "directx"):
            raise FormatError("normal_map: needs maps; convention opengl or directx")
        normal_map = (_f32(nm["strength"], "normal_map.strength"), nm["convention"])
    structure = parse_structure(doc, channels) if fmt == 4 else None     # §9
    return dict(format=fmt, seed=seed, n=n, n3=n3, tiling=tiling, noise=noise, structure=structure,
                example_size=example_size, channels=channels, rgb_range=rgb_range,
                phase_gain=phase_gain, solid_tiling=solid_tiling, refit=refit,
                anisotropy=anisotropy,
                legacy_solid="solid" not in doc, maps=maps, outputs=outputs,
                coherence=coherence, normal_map=normal_map)


# ---------------------------------------------------------------------------------------------
# §1 The generator (SplitMix64)
# ---------------------------------------------------------------------------------------------

def _mix64(z):
    """The output function of next_u64(), on a uint64 numpy array (wrapping; modifies z)."""
    z ^= z >> U64(30)
    z *= U64(MIX1)
    z ^= z >> U64(27)
    z *= U64(MIX2)
    z ^= z >> U64(31)
    return z


def splitmix_state(seed, stream):
    """§1 new(seed, stream): state = seed XOR (stream · 0xD6E8FEB86659FD93)."""
    return (seed ^ (stream * STREAM_MUL)) & MASK64


def splitmix_u64_stream(state0, count):
    """§1: the first `count` next_u64() outputs; the k-th state is state0 + (k+1)·GOLDEN."""
    k = np.arange(1, count + 1, dtype=U64)
    with np.errstate(over="ignore"):
        states = U64(state0) + k * U64(GOLDEN)
        return _mix64(states)


def gaussians(seed, stream, count):
    """§1 next_gaussian(), `count` times: s = Σ over 6 outputs of hi32 + lo32, s/2^32 − 6."""
    state0 = splitmix_state(seed, stream)
    out = np.empty(count)
    chunk = 1 << 20                                   # gaussians per pass (bounded memory)
    for start in range(0, count, chunk):
        m = min(chunk, count - start)
        with np.errstate(over="ignore"):
            first = (state0 + 6 * start * GOLDEN) & MASK64      # state before output 6·start
            v = splitmix_u64_stream(first, 6 * m).reshape(m, 6)
        s = ((v >> U64(32)) + (v & U64(0xFFFFFFFF))).sum(axis=1, dtype=U64)
        out[start:start + m] = s.astype(np.float64) / 2.0 ** 32 - 6.0
    return out


class SplitMix64:
    """§1, scalar form (Python integers), for the band offsets of §4."""

    def __init__(self, seed, stream):
        self.state = splitmix_state(seed, stream)

    def next_u64(self):
        self.state = (self.state + GOLDEN) & MASK64
        z = self.state
        z = ((z ^ (z >> 30)) * MIX1) & MASK64
        z = ((z ^ (z >> 27)) * MIX2) & MASK64
        return z ^ (z >> 31)

    def next_f64(self):
        return (self.next_u64() >> 11) * 2.0 ** -53

    def next_below(self, n):
        return min(math.floor(self.next_f64() * n), n - 1)


# ---------------------------------------------------------------------------------------------
# §2 Cook–DeRose tiles, §2b isotropic tiles, σ_N²
# ---------------------------------------------------------------------------------------------

def _down_up(arr, axis):
    """§2 step 2 on every line of `arr` along `axis`: up(down(L)), indices periodic."""
    x = np.moveaxis(arr, axis, -1)
    n = x.shape[-1]
    xp = np.take(x, np.arange(-16, n + 16), axis=-1, mode="wrap")   # xp[..., k + 16] = L[k mod n]
    # down[i] = Σ_{m=-16}^{15} a[m] · L[(2i + m) mod n],  i = 0 … n/2 − 1
    down = 0.0
    for j, a in enumerate(A_TAPS):
        m = j - 16
        down = down + a * xp[..., m + 16:m + 16 + n:2]
    # up[2j] = p[0]·down[j] + p[-2]·down[j+1];  up[2j+1] = p[1]·down[j] + p[-1]·down[j+1]
    nxt = np.roll(down, -1, axis=-1)
    up = np.empty(x.shape)
    up[..., 0::2] = 0.75 * down + 0.25 * nxt
    up[..., 1::2] = 0.25 * down + 0.75 * nxt
    return np.moveaxis(up, -1, axis)


def cook_derose_tile(seed, n, d):
    """§2: wavelet-noise tile of edge n in d dimensions, f32, numpy index [z, y, x] (x fastest)."""
    stream = STREAM_2D if d == 2 else STREAM_3D
    t = gaussians(seed, stream, n ** d).reshape((n,) * d)   # C order: x is the last axis
    c = t
    for axis in range(d - 1, -1, -1):                          # x, then y, then z
        c = _down_up(c, axis)
    b = t - c
    off = n // 2 + (1 if (n // 2) % 2 == 0 else 0)
    shifted = np.roll(b, shift=tuple([-off] * d), axis=tuple(range(d)))  # B[(x+off) mod n, ...]
    return (b + shifted).astype(F32)


def _isotropic_spectrum(seed, n, d):
    """§2b steps 1–3: the unit-magnitude spectrum F/|F| of the Gaussian values, the filter G(k),
    the band mask H(r) > 0 and the frequencies f_a per axis (numpy axis order, x last)."""
    stream = STREAM_2D if d == 2 else STREAM_3D
    w = gaussians(seed, stream, n ** d).reshape((n,) * d)
    f = np.fft.fftn(w)
    mag = np.abs(f)
    f = np.where(mag > 0, f / np.where(mag > 0, mag, 1.0), 0.0)
    k = np.arange(n)
    fa = np.where(k < n // 2, k / n, k / n - 1.0)             # cycles per coefficient
    with np.errstate(divide="ignore", invalid="ignore"):
        sa = np.where(fa == 0, 1.0, (np.sin(np.pi * fa) / (np.pi * np.where(fa == 0, 1, fa))) ** 3)
    r2 = np.zeros((1,) * d)
    s = np.ones((1,) * d)
    for axis in range(d):                                    # broadcast over the axes
        shape = [1] * d
        shape[axis] = n
        r2 = r2 + (fa * fa).reshape(shape)
        s = s * sa.reshape(shape)
    r = np.sqrt(r2)
    with np.errstate(divide="ignore", invalid="ignore"):
        t = np.log2(r / 0.125)
        h = np.where((-0.25 < t) & (t < 0.25), np.sin(np.pi / 2 * (t + 0.25) / 0.5), 0.0)
        h = np.where((0.25 <= t) & (t <= 0.75), 1.0, h)
        h = np.where((0.75 < t) & (t < 1.25), np.cos(np.pi / 2 * (t - 0.75) / 0.5), h)
        h = np.where(r == 0, 0.0, h)
    return f, h / s, h > 0, fa


def _inverse(spec, n, d):
    """§2b step 4 without the rounding: the unnormalised inverse DFT over sqrt(n^d), f64
    (numpy's ifftn divides by n^d)."""
    return np.real(np.fft.ifftn(spec)) * math.sqrt(n ** d)


def isotropic_tile(seed, n, d):
    """§2b: the same Gaussian values, filtered in frequency to a round band; f32."""
    f, g, _, _ = _isotropic_spectrum(seed, n, d)
    return _inverse(f * g, n, d).astype(F32)


def angular_power(p, fa):
    """§2c step 1: A(θ) = exp(Σ_k a_k cos(2kθ) + b_k sin(2kθ)), θ = atan2(f_y, f_x) in f64, on the
    2D grid [y, x]; p = [a_1, b_1, …, a_K, b_K] (f32 values used in f64)."""
    theta = np.arctan2(fa[:, None], fa[None, :])              # f_y from axis 0 (y), f_x from x
    e = np.zeros_like(theta)
    for k in range(1, len(p) // 2 + 1):
        a, b = float(p[2 * k - 2]), float(p[2 * k - 1])
        e = e + a * np.cos(2 * k * theta) + b * np.sin(2 * k * theta)
    return np.exp(e)


def directional_tiles(model, tile2, var2):
    """§2c: band i's tile N_i (2D), shaped by the angular power of anisotropy.bands[i] and scaled
    to the variance σ_N² of the isotropic tile; bands without a list (or an empty or all-zero one)
    read the isotropic tile itself.  Returns one tile per band of the model."""
    nb = max(len(ch["weights"]) for ch in model["channels"])
    profiles = model["anisotropy"] or []
    tiles = [tile2] * nb
    if not any(np.any(p != 0) for p in profiles):
        return tiles
    n = model["n"]
    f, g, band, fa = _isotropic_spectrum(model["seed"], n, 2)
    for i, p in enumerate(profiles):
        if i >= nb or not np.any(p != 0):
            continue
        gi = np.where(band, g * np.sqrt(angular_power(p, fa)), g)   # where H(r) > 0
        v = _inverse(f * gi, n, 2)
        var_v = noise_variance(v.astype(F32))                       # σ_V² of f32(V)
        tiles[i] = (v * math.sqrt(var2 / var_v)).astype(F32)
    return tiles


def make_tile(model, d):
    n = model["n"] if d == 2 else model["n3"]
    if model["noise"] == "isotropic":
        return isotropic_tile(model["seed"], n, d)
    return cook_derose_tile(model["seed"], n, d)


def autocorrelation(tile):
    """§2: R(lag) = Σ_j N[j]·N[j + lag] (periodic), lag ∈ [-2, 2]^d, in f64.
    Returned indexed [lag_z+2, lag_y+2, lag_x+2] (or [lag_y+2, lag_x+2]).  Computed as the
    inverse FFT of |FFT(N)|² (f64; agrees with the direct sums to ~1e-15 relative)."""
    d = tile.ndim
    t = tile.astype(np.float64)
    f = np.fft.rfftn(t)
    full = np.fft.irfftn(f * np.conj(f), s=t.shape, axes=tuple(range(d)))   # full[lag] = Σ_j N[j] N[j+lag]
    idx = np.arange(-2, 3)
    return full[np.ix_(*([idx] * d))]


def noise_variance(tile, r=None):
    """§2 σ_N² = Σ_lag Π K(lag_a) · R(lag) / n^d."""
    d = tile.ndim
    if r is None:
        r = autocorrelation(tile)
    k = K_LAG
    kern = k if d == 1 else np.multiply.outer(k, k) if d == 2 else \
        np.multiply.outer(np.multiply.outer(k, k), k)
    return float(np.sum(kern * r) / tile.size)


def phase_coefficients(tile3, r3, var3):
    """§7 phase gains: k_m = Σ_d X_{m_x}(d_x) X_{m_y}(d_y) X_{m_z}(d_z) R(d) / (n3³ σ_N²),
    m = m_x + 2 m_y + 4 m_z; computed in f64, used as f32."""
    xs = (X0, X1)
    k = np.zeros(8)
    for m in range(8):
        mx, my, mz = m & 1, (m >> 1) & 1, (m >> 2) & 1
        kern = np.multiply.outer(np.multiply.outer(xs[mz], xs[my]), xs[mx])   # [dz, dy, dx]
        k[m] = np.sum(kern * r3) / (tile3.size * var3)
    return k.astype(F32)


# ---------------------------------------------------------------------------------------------
# §4 Band offsets
# ---------------------------------------------------------------------------------------------

def band_offsets(seed, c, i, n, n3):
    """§4: 2D offset (o_x, o_y), 3D offset (o_x, o_y, o_z), blending salt (32 bits)."""
    g = SplitMix64(seed, STREAM_OFFSETS + 64 * c + i)
    o2 = (g.next_below(n), g.next_below(n))
    o3 = (g.next_below(n3), g.next_below(n3), g.next_below(n3))
    salt = g.next_u64() >> 32
    return o2, o3, salt


# ---------------------------------------------------------------------------------------------
# §3 One band (cells and weights, with the rounding of §4 "Rounding")
# ---------------------------------------------------------------------------------------------

def band_coords(x, i, D):
    """§4: u = (x − 0.5)·D·2^-i in f64 (x in f64)."""
    return (np.asarray(x, dtype=np.float64) - 0.5) * (D * 2.0 ** -i)


def round_half_away(v):
    """Rounding to the nearest integer, halves away from zero (§4 "Splitting"), in f64."""
    t = np.trunc(v)
    return t + np.where(np.abs(v - t) >= 0.5, np.sign(v), 0.0)


class Axis:
    """§4 "Splitting": one axis of a split band coordinate, u = shift + local: the shift R (f64),
    the local f32(u − R) and the step count (int64)."""

    def __init__(self, u, steps, shift):
        self.shift = shift
        self.local = (u - shift).astype(F32)
        self.steps = steps.astype(np.int64)

    def tile(self, n):
        """The tile coordinate: f32(R mod n) + local in f32 (local where R = 0)."""
        rem = np.fmod(self.shift, float(n))
        rem = np.where(rem < 0, rem + float(n), rem)
        return np.where(self.shift == 0, self.local,
                        (rem.astype(F32) + self.local).astype(F32)).astype(F32)


def split_x(u):
    """§4 "Splitting", 2D x: m = round(u / (16·G)), R = m·16·G."""
    m = round_half_away(u / STEP_X)
    return Axis(u, m, m * STEP_X)


def split_y(u):
    """§4 "Splitting", 2D y: j = round((u·c) / (8·G)), R = (j·8·G) / c."""
    j = round_half_away(u * C_SKEW / STEP_Y_HALF)
    return Axis(u, j, j * STEP_Y_HALF / C_SKEW)


def split_axis_3d(u):
    """§7: one 3D axis, m = round(u / (48·G)), R = m·48·G."""
    m = round_half_away(u / STEP_3D)
    return Axis(u, m, m * STEP_3D)


def lattice_2d(m, j):
    """§4b: the lattice shift (G·m − (G/2)·j, G·j) of the step counts (int64; the ids wrap to 32
    bits when hashed)."""
    g = SUPER_CELL
    return g * m - (g // 2) * j, g * j


def lattice_3d(m):
    """§7: the lattice shift 3·G·m_a + G·Σm on axis a."""
    g = SUPER_CELL
    total = m[0] + m[1] + m[2]
    return [3 * g * v + g * total for v in m]


def cells(u, n, shift=None):
    """§3 with §4 "Rounding": v = u + φ in f32 (reduced mod n only when |v| ≥ 2^24);
    mid = ceil(v − 0.5), t = mid − (v − 0.5); weights w_{-1} = t²/2, w_{+1} = (1−t)²/2,
    w_0 = 1 − w_{-1} − w_{+1} (f32).  Returns mid (int64) and the three weights.
    `shift` (blended 3D bands, z only): v = (u + φ) + shift, both additions in f32."""
    v = (u + PHI).astype(F32)
    if shift is not None:
        v = (v + shift).astype(F32)
    v = np.where(np.abs(v) >= EXACT_LIMIT, np.fmod(v, F32(n)), v).astype(F32)
    vm = (v - F32(0.5)).astype(F32)
    mid = np.ceil(vm).astype(F32)
    t = (mid - vm).astype(F32)
    wm = (t * t * F32(0.5)).astype(F32)
    omt = (F32(1.0) - t).astype(F32)
    wp = (omt * omt * F32(0.5)).astype(F32)
    w0 = ((F32(1.0) - wm) - wp).astype(F32)
    return mid.astype(np.int64), (wm, w0, wp)


def _axis_taps(cell, o, n, stride):
    """One axis of §3: for f = -1, 0, 1 the tap index ((mid + o + f) mod n)·stride and w_f (f64)."""
    mid, w = cell
    return [(((mid + o + f) % n) * stride, w[f + 1].astype(np.float64)) for f in (-1, 0, 1)]


def _separable(cx, cy, ox, oy):
    """True when the taps factor into a row pass and a column pass: scalar offsets, x cells
    varying along columns only (shape (1, W)) and y cells along rows only (shape (H, 1))."""
    return (np.ndim(ox) == 0 and np.ndim(oy) == 0 and np.shape(cx[0])[0] == 1
            and np.shape(cy[0])[-1] == 1)


def band_taps_2d(tile, n, cx, cy, ox, oy):
    """§3 in 2D: Σ_{f ∈ {-1,0,1}²} w_{f_x} w_{f_y} N[(mid + o + f) mod n] (9 taps), in f64.
    `tile` is an (n, n) array indexed [y, x] (the f32 values held as f64); cx/cy = (mid, weights)
    of the x/y axis, broadcastable; ox/oy integer offsets (scalars or per-pixel arrays)."""
    if _separable(cx, cy, ox, oy):
        # the same sum, computed as a pass over rows and then one over columns
        rows = sum(wy * tile[iy[:, 0] // n] for iy, wy in _axis_taps(cy, oy, n, n))   # (H, n)
        return sum(wx * rows[:, ix[0]] for ix, wx in _axis_taps(cx, ox, n, 1))        # (H, W)
    flat = tile.ravel()
    acc = 0.0
    for iy, wy in _axis_taps(cy, oy, n, n):
        for ix, wx in _axis_taps(cx, ox, n, 1):
            acc = acc + (wx * wy) * flat[iy + ix]
    return acc


def band_taps_2d_f32(tile, n, cx, cy, ox, oy):
    """band_taps_2d in the f32 order of §5 "Precision": per x tap the column sum
    (w_{-1} N_{-1} + w_0 N_0) + w_{+1} N_{+1} over y, then the same over x."""
    t32 = tile.astype(F32).ravel()
    ys = [(iy, wy.astype(F32)) for iy, wy in _axis_taps(cy, oy, n, n)]
    cols = []
    for ix, wx in _axis_taps(cx, ox, n, 1):
        p = [(wy * t32[iy + ix]).astype(F32) for iy, wy in ys]
        cols.append(((((p[0] + p[1]).astype(F32) + p[2]).astype(F32)), wx.astype(F32)))
    q = [(c * w).astype(F32) for c, w in cols]
    return ((q[0] + q[1]).astype(F32) + q[2]).astype(F32)


def band_taps_3d(tile, n3, cx, cy, cz, ox, oy, oz):
    """§3 in 3D (§7): 27 taps, index x + n3·y + n3²·z, in f64.  `tile` is (n3, n3, n3) [z, y, x]."""
    if np.ndim(cz[0]) == 0 or np.size(cz[0]) == 1:
        if np.ndim(oz) == 0:
            # one depth for the whole slice: sum the three z planes first, then §3 in 2D
            plane = sum(wz.reshape(()) * tile[int(np.reshape(iz, ())) // (n3 * n3)]
                        for iz, wz in _axis_taps(cz, oz, n3, n3 * n3))
            return band_taps_2d(plane, n3, cx, cy, ox, oy)
    flat = tile.ravel()
    acc = 0.0
    xs = _axis_taps(cx, ox, n3, 1)
    for iz, wz in _axis_taps(cz, oz, n3, n3 * n3):
        for iy, wy in _axis_taps(cy, oy, n3, n3):
            izy, wzy = iz + iy, wz * wy
            for ix, wx in xs:
                acc = acc + (wzy * wx) * flat[izy + ix]
    return acc


# ---------------------------------------------------------------------------------------------
# §4b Tiling and blending (2D)
# ---------------------------------------------------------------------------------------------

def _u32(ids):
    """Signed 64-bit lattice ids reinterpreted as u32 (two's complement, low 32 bits)."""
    return ids.astype(np.uint64).astype(U32)


def hash32(x):
    """§4b hash32 on uint32 (wrapping)."""
    x = np.asarray(x, dtype=U32)
    with np.errstate(over="ignore"):
        x = x ^ (x >> U32(16))
        x = x * U32(0x7FEB352D)
        x = x ^ (x >> U32(15))
        x = x * U32(0x846CA68B)
        x = x ^ (x >> U32(16))
    return x


def blend_corners_2d(ux, uy):
    """§4b: the three lattice corners (ids, int64) and weights (f32) of each point.
    ux: (1, W) or (H, W); uy: (H, 1) or (H, W)."""
    ax = (ux / BLEND_CELL).astype(F32)
    ay = (uy / BLEND_CELL).astype(F32)
    sx = (ax - (ay * INV_SQRT3).astype(F32)).astype(F32)
    sy = (ay * TWO_OVER_SQRT3).astype(F32)
    sx, sy = np.broadcast_arrays(sx, sy)
    flx, fly = np.floor(sx), np.floor(sy)
    bx, by = flx.astype(np.int64), fly.astype(np.int64)
    fx = (sx - flx).astype(F32)
    fy = (sy - fly).astype(F32)
    t = ((F32(1.0) - fx) - fy).astype(F32)
    up = t > 0
    one = F32(1.0)
    corners = [
        (np.where(up, bx, bx + 1), np.where(up, by, by + 1), np.where(up, t, -t)),
        (np.where(up, bx, bx + 1), np.where(up, by + 1, by), np.where(up, fy, one - fy)),
        (np.where(up, bx + 1, bx), np.where(up, by, by + 1), np.where(up, fx, one - fx)),
    ]
    return [(cx, cy, w.astype(F32)) for cx, cy, w in corners]


def blend_key(salt):
    """The band's blending key: hash32(salt).  §4b hashes corners as hash32(id_x ^ hash32(id_y ^
    hash32(salt))); §7 as hash32(id_x ^ hash32(id_y ^ hash32(id_z ^ key))) with "key the band's
    blending key (§4)", a term §4 never defines; §8 stores hash32(salt) as the blending key, and
    that is what matches pistex in 3D (the bare salt does not)."""
    return hash32(salt)


def band_2d_f32(tile, n, cx, cy, o2, salt, corners, up):
    """§5 "Precision": one 2D band in the f32 order pistex uses, as (sum, factor): periodic,
    (band(q), 1); blended, (Σ_k w_k·band_k in the order (b_x+1, b_y), (b_x, b_y+1), (b_x, b_y) in a
    lower triangle and (b_x+1, b_y+1), (b_x+1, b_y), (b_x, b_y+1) in an upper one, and
    f32(1/sqrt((w_0² + w_1²) + w_2²)) with the weights in §4b's order)."""
    ox, oy = o2
    if corners is None:
        return band_taps_2d_f32(tile, n, cx, cy, ox, oy), F32(1.0)
    key = blend_key(salt)
    terms = []
    for idx, idy, w in corners:
        h = hash32(_u32(idx) ^ hash32(_u32(idy) ^ key))
        hx = (h % U32(n)).astype(np.int64)
        hy = ((h >> U32(16)) % U32(n)).astype(np.int64)
        terms.append((band_taps_2d_f32(tile, n, cx, cy, ox + hx, oy + hy) * w).astype(F32))
    lower_sum = (((terms[2] + terms[1]).astype(F32)) + terms[0]).astype(F32)
    upper_sum = (((terms[0] + terms[1]).astype(F32)) + terms[2]).astype(F32)
    w2 = [(w * w).astype(F32) for _, _, w in corners]
    ss = ((w2[0] + w2[1]).astype(F32) + w2[2]).astype(F32)
    return np.where(up, upper_sum, lower_sum), (F32(1.0) / np.sqrt(ss)).astype(F32)


def cell_slopes(u, n):
    """§7d: the derivatives of the weights (w_{-1}, w_0, w_{+1}) with respect to the coordinate:
    (−t, 2t − 1, 1 − t), f32, t as in `cells`."""
    v = (u + PHI).astype(F32)
    v = np.where(np.abs(v) >= EXACT_LIMIT, np.fmod(v, F32(n)), v).astype(F32)
    vm = (v - F32(0.5)).astype(F32)
    t = (np.ceil(vm).astype(F32) - vm).astype(F32)
    return (-t, (F32(2.0) * t - F32(1.0)).astype(F32), (F32(1.0) - t).astype(F32))


def blend_upper(ux, uy):
    """§4b: whether each point lies in the upper triangle of its cell (t ≤ 0)."""
    ax = (ux / BLEND_CELL).astype(F32)
    ay = (uy / BLEND_CELL).astype(F32)
    sx = (ax - (ay * INV_SQRT3).astype(F32)).astype(F32)
    sy = (ay * TWO_OVER_SQRT3).astype(F32)
    sx, sy = np.broadcast_arrays(sx, sy)
    fx = (sx - np.floor(sx)).astype(F32)
    fy = (sy - np.floor(sy)).astype(F32)
    return ~(((F32(1.0) - fx) - fy).astype(F32) > 0)


# §7d: d(f_x)/du, d(f_y)/du of the skew, and d(t)/du = −(d f_x + d f_y), in f32
DFX = (F32(1.0) / BLEND_CELL, F32(-INV_SQRT3 / BLEND_CELL))
DFY = (F32(0.0), F32(TWO_OVER_SQRT3 / BLEND_CELL))
DT = (F32(-(DFX[0] + DFY[0])), F32(-(DFX[1] + DFY[1])))


def band_taps_2d_point(t32, n, cx, cy, dx, dy, ox, oy):
    """§7d "Precision": §3 in 2D with its gradient in pistex's point order, f32: per tap row f_y
    in order, h = (w_{-1}(x)·N_{-1} + w_0(x)·N_0) + w_{+1}(x)·N_{+1} along x and dh the same with
    the x weights' slopes dx; value = Σ_rows w(y)·h, ∂/∂v_x = Σ_rows w(y)·dh, ∂/∂v_y =
    Σ_rows w'(y)·h, each summed over the rows in order.  `t32` is the flat f32 tile."""
    mx, wx = cx
    my, wy = cy
    ix = [(mx + ox + f) % n for f in (-1, 0, 1)]
    iy = [((my + oy + f) % n) * n for f in (-1, 0, 1)]
    v = gx = gy = None
    for r in range(3):
        row = [t32[iy[r] + ix[j]] for j in range(3)]
        h = ((((wx[0] * row[0]).astype(F32) + (wx[1] * row[1]).astype(F32)).astype(F32)
              + (wx[2] * row[2]).astype(F32))).astype(F32)
        dh = ((((dx[0] * row[0]).astype(F32) + (dx[1] * row[1]).astype(F32)).astype(F32)
               + (dx[2] * row[2]).astype(F32))).astype(F32)
        a, b, c = ((wy[r] * h).astype(F32), (wy[r] * dh).astype(F32),
                   (dy[r] * h).astype(F32))
        v = a if v is None else (v + a).astype(F32)
        gx = b if gx is None else (gx + b).astype(F32)
        gy = c if gy is None else (gy + c).astype(F32)
    return v, gx, gy


def band_2d_point(t32, n, qx, qy, up, o2, salt, corners):
    """§7d "Precision": one 2D band's value and gradient with respect to u (not yet times D·2^-i)
    in pistex's point order, f32, at the tile coordinates (qx, qy) (§4 "Splitting"), periodic or
    blended over `corners` (ids with the lattice shift; `up` of the locals) (§4b order: lower
    (b_x, b_y), (b_x, b_y+1), (b_x+1, b_y); upper (b_x+1, b_y+1), (b_x+1, b_y), (b_x, b_y+1)):
    S = Σ_k w_k·band_k (w_k = 0 skipped), ∂S = Σ_k (∂w_k·band_k + w_k·∂band_k) (the pair summed
    first, every corner), Σ_k w_k ∂w_k, in corner order; value S·norm, gradient
    norm·∂S − ((norm³)·Σ w ∂w)·S with norm³ = (norm·norm)·norm."""
    cx, cy = cells(qx, n), cells(qy, n)
    dx, dy = cell_slopes(qx, n), cell_slopes(qy, n)
    ox, oy = o2
    if corners is None:
        return band_taps_2d_point(t32, n, cx, cy, dx, dy, ox, oy)
    key = blend_key(salt)
    zero = np.zeros(np.broadcast(qx, qy).shape, dtype=F32)
    s, dsx, dsy, wwx, wwy, ss = zero, zero, zero, zero, zero, None
    for (idx, idy, w), sl in zip(corners, (DT, DFY, DFX)):
        h = hash32(_u32(idx) ^ hash32(_u32(idy) ^ key))
        hx = (h % U32(n)).astype(np.int64)
        hy = ((h >> U32(16)) % U32(n)).astype(np.int64)
        t, tx, ty = band_taps_2d_point(t32, n, cx, cy, dx, dy, ox + hx, oy + hy)
        dwx = np.where(up, -sl[0], sl[0]).astype(F32)     # the upper triangle's slopes: negated
        dwy = np.where(up, -sl[1], sl[1]).astype(F32)
        s = np.where(w != 0, (s + (w * t).astype(F32)).astype(F32), s)
        dsx = (dsx + ((dwx * t).astype(F32) + (w * tx).astype(F32)).astype(F32)).astype(F32)
        dsy = (dsy + ((dwy * t).astype(F32) + (w * ty).astype(F32)).astype(F32)).astype(F32)
        wwx = (wwx + (w * dwx).astype(F32)).astype(F32)
        wwy = (wwy + (w * dwy).astype(F32)).astype(F32)
        w2 = (w * w).astype(F32)
        ss = w2 if ss is None else (ss + w2).astype(F32)
    norm = (F32(1.0) / np.sqrt(ss)).astype(F32)
    norm3 = ((norm * norm).astype(F32) * norm).astype(F32)
    vx = ((norm * dsx).astype(F32) - ((norm3 * wwx).astype(F32) * s).astype(F32)).astype(F32)
    vy = ((norm * dsy).astype(F32) - ((norm3 * wwy).astype(F32) * s).astype(F32)).astype(F32)
    return (s * norm).astype(F32), vx, vy


# ---------------------------------------------------------------------------------------------
# §7 The solid texture: blended 3D bands and phase gains
# ---------------------------------------------------------------------------------------------

def blend_corners_3d(ux, uy, uz):
    """§7 "Blended 3D bands": simplex-lattice corners (ids) and weights of each point."""
    ax = (ux / BLEND_CELL).astype(F32)
    ay = (uy / BLEND_CELL).astype(F32)
    az = (uz / BLEND_CELL).astype(F32)
    # §7: the skew is ((a_x + a_y) + a_z) · f32(1/3) in f32 (dividing by 3 instead differs by an
    # ulp of s, 1e-3 of a weight at 1e5 px)
    ssum = (((ax + ay).astype(F32) + az).astype(F32) * ONE_THIRD).astype(F32)
    s = [np.asarray((a + ssum).astype(F32)) for a in (ax, ay, az)]
    s = np.broadcast_arrays(*s)
    fl = [np.floor(c) for c in s]
    b = [c.astype(np.int64) for c in fl]
    f = [(c - fc).astype(F32) for c, fc in zip(s, fl)]
    fx, fy, fz = f
    xy, yz, xz = fx >= fy, fy >= fz, fx >= fz
    # order of axes by decreasing f (0 = x, 1 = y, 2 = z); ties x before y before z
    first = np.where(xy, np.where(xz, 0, 2), np.where(yz, 1, 2))
    third = np.where(xy, np.where(yz, 2, 1), np.where(xz, 2, 0))
    second = 3 - first - third
    fstack = np.stack(f)
    f1 = np.take_along_axis(fstack, first[None], 0)[0]
    f2 = np.take_along_axis(fstack, second[None], 0)[0]
    f3 = np.take_along_axis(fstack, third[None], 0)[0]
    one = F32(1.0)
    weights = [(one - f1).astype(F32), (f1 - f2).astype(F32), (f2 - f3).astype(F32), f3]
    e1 = [(first == a).astype(np.int64) for a in range(3)]
    e2 = [(second == a).astype(np.int64) for a in range(3)]
    ids = [
        b,
        [b[a] + e1[a] for a in range(3)],
        [b[a] + e1[a] + e2[a] for a in range(3)],
        [b[a] + 1 for a in range(3)],
    ]
    return [(idk[0], idk[1], idk[2], w) for idk, w in zip(ids, weights)]


def phase_gain(kc, cx, cy, cz):
    """§7 phase gains: v = ((k0 + k1 ux) + (k2 + k3 ux) uy) + ((k4 + k5 ux) + (k6 + k7 ux) uy) uz,
    u_a = 4·w_{-1}·w_{+1} per axis; the band is divided by sqrt(v).  f32."""
    def uu(c):
        return (F32(4.0) * c[1][0] * c[1][2]).astype(F32)
    ux, uy, uz = uu(cx), uu(cy), uu(cz)
    k = kc
    lo = ((k[0] + k[1] * ux) + (k[2] + k[3] * ux) * uy).astype(F32)
    hi = ((k[4] + k[5] * ux) + (k[6] + k[7] * ux) * uy).astype(F32)
    v = (lo + hi * uz).astype(F32)
    return np.sqrt(v).astype(F32)


def band_3d(tile, n3, cx, cy, uz, o3, salt, corners, kc):
    """§7: one 3D band's value, periodic or blended over `corners`, with the phase gains (kc).
    Blended: each corner also shifts its z coordinate by its hashed depth shift dz (z_fraction)
    and so has its own phase gain."""
    ox, oy, oz = o3
    if corners is None:
        cz = cells(uz, n3)
        val = band_taps_3d(tile, n3, cx, cy, cz, ox, oy, oz)
        if kc is not None:
            val = val / phase_gain(kc, cx, cy, cz).astype(np.float64)
        return val
    key = blend_key(salt)
    num = 0.0
    den = 0.0
    for idx, idy, idz, w in corners:
        h = hash32(_u32(idx) ^ hash32(_u32(idy) ^ hash32(_u32(idz) ^ key)))
        hx = (h % U32(n3)).astype(np.int64)
        hy = ((h >> U32(10)) % U32(n3)).astype(np.int64)
        hz = ((h >> U32(20)) % U32(n3)).astype(np.int64)
        frac = z_fraction(h)
        cz = cells(uz, n3, shift=frac)              # v_z = (u_z + φ) + frac, f32
        val = band_taps_3d(tile, n3, cx, cy, cz, ox + hx, oy + hy, oz + hz)
        if kc is not None:
            val = val / phase_gain(kc, cx, cy, cz).astype(np.float64)
        w64 = w.astype(np.float64)
        num = num + w64 * val
        den = den + w64 * w64
    return num / np.sqrt(den)


def band_taps_3d_f32(t32, n3, cx, cy, cz, ox, oy, oz):
    """§5 "Precision" in 3D: per z tap, per y tap the x sum (w_{-1} N + w_0 N) + w_{+1} N, summed
    over y as ((w_y N_y) …) in order, then over z the same way; f32."""
    xs = [(ix, wx.astype(F32)) for ix, wx in _axis_taps(cx, ox, n3, 1)]
    total = None
    for iz, wz in _axis_taps(cz, oz, n3, n3 * n3):
        plane = None
        for iy, wy in _axis_taps(cy, oy, n3, n3):
            q = [(wx * t32[iz + iy + ix]).astype(F32) for ix, wx in xs]
            row = ((q[0] + q[1]).astype(F32) + q[2]).astype(F32)
            term = (wy.astype(F32) * row).astype(F32)
            plane = term if plane is None else (plane + term).astype(F32)
        term = (wz.astype(F32) * plane).astype(F32)
        total = term if total is None else (total + term).astype(F32)
    return total


def band_3d_blend_f32(t32, n3, cx, cy, uz, o3, salt, corners, kc):
    """§7 blended 3D band in pistex's f32 order: Σ_k (w_k · 1/sqrt(v_k)) · band_k over the corners
    in order (w_k = 0 skipped), times f32(1/sqrt(((w_0² + w_1²) + w_2²) + w_3²))."""
    ox, oy, oz = o3
    key = blend_key(salt)
    total = None
    for idx, idy, idz, w in corners:
        h = hash32(_u32(idx) ^ hash32(_u32(idy) ^ hash32(_u32(idz) ^ key)))
        hx = (h % U32(n3)).astype(np.int64)
        hy = ((h >> U32(10)) % U32(n3)).astype(np.int64)
        hz = ((h >> U32(20)) % U32(n3)).astype(np.int64)
        cz = cells(uz, n3, shift=z_fraction(h))
        val = band_taps_3d_f32(t32, n3, cx, cy, cz, ox + hx, oy + hy, oz + hz)
        wg = w.astype(F32)
        if kc is not None:
            wg = (wg * (F32(1.0) / phase_gain(kc, cx, cy, cz)).astype(F32)).astype(F32)
        term = np.where(w == 0, F32(0.0), (wg * val).astype(F32)).astype(F32)
        total = term if total is None else (total + term).astype(F32)
    ss = None
    for _, _, _, w in corners:
        w2 = (w * w).astype(F32)
        ss = w2 if ss is None else (ss + w2).astype(F32)
    return total, (F32(1.0) / np.sqrt(ss)).astype(F32)


def z_fraction(h):
    """§7: the corner's depth shift dz = (hash32(h) >> 8)·2^-24, in [0, 1), exact in f32
    (hash32(h)/2^32 rounded to f32 instead is off by an ulp of v_z far from z = 0)."""
    return ((hash32(h) >> U32(8)).astype(np.float64) * 2.0 ** -24).astype(F32)


# ---------------------------------------------------------------------------------------------
# §5 A channel's value: the transfer curve (monotone cubic Hermite, Fritsch & Carlson)
# ---------------------------------------------------------------------------------------------

class Curve:
    """§5: the monotone cubic through (z_j, q_j), z_j = −2.5 + j·h, h = f32(5/(K−1)), linear tails,
    then clamped to the channel's range (if any); every step in f32 in the order §5 gives."""

    def __init__(self, q, rng):
        q = np.asarray(q, dtype=F32)
        k = len(q)
        self.k = k
        self.q = q
        self.h = F32(F32(5.0) / F32(k - 1))
        self.inv_h = F32(F32(1.0) / self.h)
        self.z0 = F32(-2.5)
        h = self.h
        delta = [F32((q[j + 1] - q[j]) / h) for j in range(k - 1)]
        m = [F32(0.0)] * k
        m[0] = delta[0]
        m[-1] = delta[-1]
        for j in range(1, k - 1):
            m[j] = F32(0.0) if F32(delta[j - 1] * delta[j]) <= 0 else \
                F32(F32(0.5) * F32(delta[j - 1] + delta[j]))
        for j in range(k - 1):
            d = delta[j]
            if d == 0:
                m[j] = F32(0.0)
                m[j + 1] = F32(0.0)
                continue
            a = F32(m[j] / d)
            b = F32(m[j + 1] / d)
            ss = F32(F32(a * a) + F32(b * b))
            if ss > 9:
                tau = F32(F32(3.0) / np.sqrt(ss))
                m[j] = F32(F32(tau * a) * d)
                m[j + 1] = F32(F32(tau * b) * d)
        self.m = np.array(m, dtype=F32)
        c = np.zeros((k - 1, 4), dtype=F32)
        for j in range(k - 1):
            p0, p1 = q[j], q[j + 1]
            m0, m1 = F32(h * self.m[j]), F32(h * self.m[j + 1])
            c[j, 0] = p0
            c[j, 1] = m0
            c[j, 2] = F32(F32(F32(F32(F32(-3.0) * p0) - F32(F32(2.0) * m0)) + F32(F32(3.0) * p1)) - m1)
            c[j, 3] = F32(F32(F32(F32(F32(2.0) * p0) + m0) - F32(F32(2.0) * p1)) + m1)
        self.c = c
        self.range = None if rng is None else (F32(rng[0]), F32(rng[1]))

    def _pieces(self, z):
        z = np.asarray(z, dtype=F32)
        k = self.k
        d = (z - self.z0).astype(F32)
        s = (d * self.inv_h).astype(F32)
        last = F32(k - 1)
        j = np.clip(np.floor(s), 0, k - 2).astype(np.int64)
        t = (s - j.astype(F32)).astype(F32)
        return z, d, s, last, j, t

    def unclamped(self, z):
        z, d, s, last, j, t = self._pieces(z)
        c = self.c[j]
        inside = (c[..., 0] + t * (c[..., 1] + t * (c[..., 2] + t * c[..., 3]).astype(F32)
                                   ).astype(F32)).astype(F32)
        below = (self.q[0] + (self.m[0] * d).astype(F32)).astype(F32)
        above = (self.q[-1] + ((self.m[-1] * (s - last).astype(F32)).astype(F32)
                               * self.h).astype(F32)).astype(F32)
        return np.where(s <= 0, below, np.where(s >= last, above, inside)).astype(F32)

    def __call__(self, z):
        v = self.unclamped(z)
        if self.range is not None:
            v = np.minimum(np.maximum(v, self.range[0]), self.range[1])
        return v.astype(F32)

    def slope(self, z):
        """§7d: dS/dz: the cubic's derivative inside, the end slopes outside, 0 where the range
        clamps."""
        z, d, s, last, j, t = self._pieces(z)
        c = self.c[j]
        inner = (c[..., 1] + t * (F32(2.0) * c[..., 2] + (t * F32(3.0)).astype(F32) * c[..., 3]
                                  ).astype(F32)).astype(F32)
        inner = (inner * self.inv_h).astype(F32)
        out = np.where(s <= 0, self.m[0], np.where(s >= last, self.m[-1], inner)).astype(F32)
        if self.range is not None:
            u = self.unclamped(z)
            out = np.where((u < self.range[0]) | (u > self.range[1]), F32(0.0), out)
        return out.astype(F32)


def sigma_m(ch, var2):
    """§5 σ_M: the channel's `sigma`, else sqrt(σ_N² · Σ w_i²)."""
    if ch["sigma"] is not None:
        return float(ch["sigma"])
    w = ch["weights"].astype(np.float64)
    return math.sqrt(var2 * float(np.sum(w * w)))


def channel_gains(ch, var2, var3):
    """§5 / §7: the 2D gains g_i (w_i/σ_M, or w_i for Gaussian channels) and the 3D gains
    (weights_3d[i]/σ_M or weights_3d[i]; None without weights_3d: §7c), f32; the quotients as
    w · (1/σ_M) in f64."""
    w = ch["weights"].astype(np.float64)
    quant = ch["transfer"][0] == "quantiles"
    sm = sigma_m(ch, var2)
    if quant:
        g2 = (w * (1.0 / sm) if sm > 0 else np.zeros_like(w)).astype(F32)
    else:
        g2 = w.astype(F32)
    g3 = None
    if ch["weights_3d"] is not None:
        w3 = ch["weights_3d"].astype(np.float64)
        g3 = ((w3 * (1.0 / sm) if sm > 0 else np.zeros_like(w3)) if quant else w3).astype(F32)
    return g2, g3


# ---------------------------------------------------------------------------------------------
# §7b Anti-aliased renders (frequency clamping)
# ---------------------------------------------------------------------------------------------

def fades(F, nbands):
    """§7b step 1: fade_i = min(max(2 − F/2^i, 0), 1), f32."""
    i = np.arange(nbands)
    return np.clip(F32(2.0) - (F32(F) / F32(2.0) ** i.astype(F32)).astype(F32), 0, 1).astype(F32)


def filtered_curve(curve, g2, fade, var2, rng, extra=0.0):
    """§7b step 2: the curve averaged over the missing detail (quantile channels), or None;
    `extra`: the structure layer's removed variance (§9 "Anti-aliased renders"), the sum's start."""
    g = g2.astype(np.float64)
    f2 = (fade * fade).astype(F32).astype(np.float64)
    v = float(extra)                           # §9: the detail's share first
    for i in range(len(g)):                    # in band order, f64
        v += g[i] * g[i] * var2 * (1.0 - f2[i])
    if not v > 0:
        return None
    kk = np.arange(160)
    uk = -4.0 + (kk + 0.5) * 0.05
    wk = np.exp(-uk * uk / 2)
    zj = float(curve.z0) + np.arange(curve.k) * float(curve.h)
    arg = (zj[:, None] + math.sqrt(v) * uk[None, :]).astype(F32).astype(np.float64)
    # both sums in increasing k (cumsum is sequential; numpy's sum is pairwise)
    qn = np.cumsum(curve(arg) * wk[None, :], axis=1)[:, -1] / np.cumsum(wk)[-1]
    qn = qn.astype(F32)
    qn = np.maximum.accumulate(qn).astype(F32)
    return Curve(qn, rng)


# ---------------------------------------------------------------------------------------------
# §9 The structure layer (format 4): the embedded image, its mips and the lattice of patches
# ---------------------------------------------------------------------------------------------

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
SQRT3 = math.sqrt(3.0)                      # §9 "Lattice": e_y = e·√3/2 in f64
DETAIL_ZERO = 32768                         # §9 "Dequantisation": value = (q − 32768)·s_c
MAX_DETAIL = 4096                           # §9 Fields: W, H in 16..=4096


def _unfilter(raw, width, height, bpp):
    """PNG filters 0–4 undone, row by row: the image's bytes, (height, width·bpp) uint8."""
    stride = width * bpp
    out = np.zeros((height, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.int64)
    for y in range(height):
        start = y * (stride + 1)
        ftype = raw[start]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride, offset=start + 1).astype(np.int64)
        if ftype == 0:
            cur = line
        elif ftype == 1:                                   # Sub: running sums per byte lane
            cur = (np.cumsum(line.reshape(width, bpp), axis=0) & 0xFF).ravel()
        elif ftype == 2:                                   # Up
            cur = (line + prev) & 0xFF
        elif ftype in (3, 4):                              # Average, Paeth: byte by byte
            lb, pb = line.tolist(), prev.tolist()
            cb = [0] * stride
            for i in range(stride):
                a = cb[i - bpp] if i >= bpp else 0
                b = pb[i]
                if ftype == 3:
                    cb[i] = (lb[i] + ((a + b) >> 1)) & 0xFF
                else:
                    c = pb[i - bpp] if i >= bpp else 0
                    cb[i] = (lb[i] + _paeth(a, b, c)) & 0xFF
            cur = np.array(cb, dtype=np.int64)
        else:
            raise FormatError(f"structure.detail: PNG filter type {ftype} in row {y}")
        out[y] = cur
        prev = cur
    return out


def decode_groups(texts, width, height, channels):
    """§9 "Materials": a material's `detail`, one image per three channels in order (the last
    one grey, grey and alpha, or RGB for the channels left) → the (H, W, C) samples."""
    groups = -(-channels // 3)
    if not (isinstance(texts, list) and len(texts) == groups):
        raise FormatError(f"structure.detail: a list of {groups} images, one per three of the "
                          f"{channels} channels")
    return np.concatenate([decode_detail(t, width, height, min(3, channels - 3 * g),
                                         f"structure.detail[{g}]")
                           for g, t in enumerate(texts)], axis=2)


def decode_detail(text, width, height, channels, what="structure.detail"):
    """§9 "The embedded image": the `detail` string → the (H, W, C) 16-bit samples (int64).
    Refuses (FormatError) what a reader must refuse: text longer than a W × H image needs or
    that is not base64, data that is not a
    PNG (signature, chunk lengths and CRCs, IHDR first, IEND last), a PNG other than 16-bit grey
    (C = 1) or RGB (C = 3) of W × H without interlace, and image data that does not inflate to
    exactly H·(1 + 2·C·W) bytes: a truncated stream or a decompression bomb, which is never
    inflated beyond that size. (A material's groups of two channels are grey and alpha.)"""
    if not isinstance(text, str):
        raise FormatError(f"{what}: not a string")
    samples = 2 * channels * width * height
    bound = samples + samples // 64 + 65536            # a PNG of noise: a little over its samples
    if len(text) > -(-bound // 3) * 4 + 4:
        raise FormatError(f"{what}: {len(text)} base64 characters, more than a {width}x{height} "
                          "image needs")
    try:
        data = base64.b64decode(text.encode("ascii"), validate=True)
    except (ValueError, UnicodeEncodeError, binascii.Error) as e:
        raise FormatError(f"{what}: not base64 ({e})") from None
    if data[:8] != PNG_SIGNATURE:
        raise FormatError(f"{what}: not a PNG (no PNG signature)")
    pos, ihdr, idat, ended = 8, None, [], False
    while pos < len(data):
        if pos + 12 > len(data):
            raise FormatError(f"{what}: PNG truncated inside a chunk header")
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        if length > 0x7FFFFFFF or pos + 12 + length > len(data):
            raise FormatError(f"{what}: PNG truncated (chunk {kind!r} of {length} bytes)")
        body = data[pos + 8:pos + 8 + length]
        (crc,) = struct.unpack(">I", data[pos + 8 + length:pos + 12 + length])
        if zlib.crc32(kind + body) & 0xFFFFFFFF != crc:
            raise FormatError(f"{what}: PNG chunk {kind!r} fails its CRC")
        pos += 12 + length
        if ihdr is None and kind != b"IHDR":
            raise FormatError(f"{what}: PNG does not start with IHDR")
        if kind == b"IHDR":
            if ihdr is not None or length != 13:
                raise FormatError(f"{what}: bad PNG IHDR")
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            ended = True
            break
        elif kind[0:1].isupper() and kind != b"PLTE":
            raise FormatError(f"{what}: unknown critical PNG chunk {kind!r}")
    if not ended:
        raise FormatError(f"{what}: PNG truncated (no IEND)")
    w, h, depth, color, comp, filt, interlace = ihdr
    want_color = {1: 0, 2: 4, 3: 2}[channels]
    if depth != 16 or color != want_color:
        name = {1: "grey", 2: "grey and alpha", 3: "RGB"}[channels]
        raise FormatError(f"{what}: PNG of bit depth {depth}, colour type {color}; want 16-bit "
                          f"{name} (colour type {want_color})")
    if (w, h) != (width, height):
        raise FormatError(f"{what}: PNG of {w}x{h}, structure.size is {width}x{height}")
    if comp != 0 or filt != 0 or interlace != 0:
        raise FormatError(f"{what}: PNG compression {comp}, filter {filt}, interlace "
                          f"{interlace}; want 0, 0, 0")
    expected = height * (1 + 2 * channels * width)
    inflater = zlib.decompressobj()
    try:
        raw = inflater.decompress(b"".join(idat), expected + 1)   # never more than that
    except zlib.error as e:
        raise FormatError(f"{what}: PNG image data damaged ({e})") from None
    if len(raw) > expected:
        raise FormatError(f"{what}: PNG image data inflates beyond {expected} bytes "
                          "(H·(1 + 2·C·W): a decompression bomb)")
    if not inflater.eof or len(raw) < expected:
        raise FormatError(f"{what}: PNG image data truncated ({len(raw)} of {expected} bytes)")
    if inflater.unused_data:
        raise FormatError(f"{what}: PNG image data has bytes after its zlib stream")
    rows = _unfilter(raw, width, height, 2 * channels)
    return rows.view(">u2").reshape(height, width, channels).astype(np.int64)


def parse_structure(doc, channels):
    """§9 Fields: the `structure` object, validated; its image decoded and its mips built."""
    s = doc["structure"]
    keys = {"size", "levels", "edge", "sharpness", "seed", "flip", "fade", "scale", "band_gain",
            "detail"}
    _keys(s, keys, keys, "structure")
    levels = _int(s["levels"], "structure.levels")
    if not 1 <= levels <= 12:
        raise FormatError("structure.levels: must be 1..=12")
    size = s["size"]
    if not (isinstance(size, list) and len(size) == 2):
        raise FormatError("structure.size: must be [W, H]")
    width, height = (_int(v, "structure.size") for v in size)
    step = 1 << (levels - 1)
    for v in (width, height):
        if not 16 <= v <= MAX_DETAIL or v % step:
            raise FormatError(f"structure.size: each in 16..=4096 and a multiple of {step} "
                              "(2^(levels − 1))")
    edge = s["edge"]
    if isinstance(edge, bool) or not isinstance(edge, (int, float)):
        raise FormatError("structure.edge: not a number")
    edge = float(edge)                                        # §9: read as f64
    if not (math.isfinite(edge) and 4.0 <= edge <= min(width, height)):
        raise FormatError("structure.edge: must be in 4..=min(W, H)")
    gamma = _int(s["sharpness"], "structure.sharpness")
    if not 1 <= gamma <= 16:
        raise FormatError("structure.sharpness: must be 1..=16")
    seed = _int(s["seed"], "structure.seed")
    if not 0 <= seed <= 0xFFFFFFFF:
        raise FormatError("structure.seed: must be a 32-bit unsigned integer")
    flip = s["flip"]
    if not isinstance(flip, bool):
        raise FormatError("structure.flip: must be true or false")
    fade = s["fade"]
    if not (isinstance(fade, list) and len(fade) == 2):
        raise FormatError("structure.fade: must be [λ0, λ1]")
    lam0, lam1 = (_f32(v, "structure.fade") for v in fade)
    if not (0 <= lam0 < lam1 <= levels - 1):
        raise FormatError("structure.fade: must have 0 <= λ0 < λ1 <= levels − 1")
    nc = len(channels)
    scale = s["scale"]
    if not (isinstance(scale, list) and len(scale) == nc):
        raise FormatError(f"structure.scale: one number per channel ({nc})")
    scale = np.array([_f32(v, "structure.scale") for v in scale], dtype=F32)
    if np.any(scale <= 0) or np.any(scale > 1):
        raise FormatError("structure.scale: each in (0, 1]")
    gains = s["band_gain"]
    if not (isinstance(gains, list) and len(gains) == nc):
        raise FormatError(f"structure.band_gain: one list per channel ({nc})")
    band_gain = []
    for c, lst in enumerate(gains):
        nw = len(channels[c]["weights"])
        if not (isinstance(lst, list) and len(lst) == nw):
            raise FormatError(f"structure.band_gain[{c}]: as many as the channel's weights ({nw})")
        g = np.array([_f32(v, "structure.band_gain") for v in lst], dtype=F32)
        if np.any(g < 0) or np.any(g > 1):
            raise FormatError(f"structure.band_gain[{c}]: each in 0..=1")
        band_gain.append(g)
    if doc.get("maps") is not None:                  # §9 "Materials": one image per 3 channels
        q = decode_groups(s["detail"], width, height, nc)
    else:
        q = decode_detail(s["detail"], width, height, nc)
    mips = detail_mips(q, scale, levels)
    return dict(size=(width, height), levels=levels, edge=edge, sharpness=gamma, seed=seed,
                flip=flip, fade=(lam0, lam1), scale=scale, band_gain=band_gain, mips=mips,
                variances=[level_mean_square(m, l > 0) for l, m in enumerate(mips)])


def level_mean_square(m, between):
    """§9 "Dequantisation and mips": per channel, the mean square of level `m` (H_l, W_l, C): of its
    texels for level 0, of its bilinear samples at the 16 phases ((k + 0.5)/4, (j + 0.5)/4) between
    texels (with wrap-around) for the coarser levels."""
    a = m.astype(np.float64)
    if not between:
        return np.mean(a ** 2, axis=(0, 1))
    r = np.roll(a, -1, axis=1)
    d = np.roll(a, -1, axis=0)
    dr = np.roll(r, -1, axis=0)
    total = np.zeros(a.shape[2])
    for py in range(4):
        for px in range(4):
            fx, fy = (px + 0.5) / 4.0, (py + 0.5) / 4.0
            top = a + fx * (r - a)
            bottom = d + fx * (dr - d)
            total += np.sum((top + fy * (bottom - top)) ** 2, axis=(0, 1))
    return total / (16 * a.shape[0] * a.shape[1])


def detail_mips(q, scale, levels):
    """§9 "Mips": level 0 = f32(q − 32768)·s_c; level l+1's texel (m, n) =
    (((t(2m, 2n) + t(2m+1, 2n)) + t(2m, 2n+1)) + t(2m+1, 2n+1))·0.25, all in f32.
    Each level is an (H_l, W_l, C) f32 array."""
    base = ((q - DETAIL_ZERO).astype(F32) * scale[None, None, :]).astype(F32)
    mips = [base]
    for _ in range(1, levels):
        p = mips[-1]
        s = (((p[0::2, 0::2] + p[0::2, 1::2]).astype(F32) + p[1::2, 0::2]).astype(F32)
             + p[1::2, 1::2]).astype(F32)
        mips.append((s * F32(0.25)).astype(F32))
    return mips


def structure_level(st, footprint, aa):
    """§9 "Mip level and fade": (α, l, t) of a render of footprint F (f32; 1 without
    anti-aliasing), or None where the layer has faded out (λ ≥ λ1)."""
    lam = F32(np.log2(F32(footprint))) if aa and footprint > 1 else F32(0.0)
    lam0, lam1 = st["fade"]
    if lam >= lam1:
        return None
    alpha = F32(min(max(F32(F32(lam1 - lam) / F32(lam1 - lam0)), F32(0.0)), F32(1.0)))
    m = max(F32(lam - F32(0.5)), F32(0.0))              # the mip half a level finer than λ
    level = min(int(np.floor(m)), st["levels"] - 1)
    t = F32(0.0) if level == st["levels"] - 1 else F32(m - F32(level))
    return alpha, level, t


def structure_removed_variance(st, lvl):
    """§9 "Anti-aliased renders": the detail variance a render of mip state `lvl` leaves out, per
    channel, in z units: max(var_0 − α²·((1 − t)·var_l + t·var_(l+1)), 0) (f64)."""
    var = st["variances"]
    if lvl is None:
        return var[0].copy()
    alpha, level, t = float(lvl[0]), lvl[1], float(lvl[2])
    kept = alpha * alpha * ((1.0 - t) * var[level] + t * var[level + 1])
    return np.maximum(var[0] - kept, 0.0)


STRUCTURE_MIN_WEIGHT = F32(1.0 / 256.0)


def structure_share(w):
    """§9 step 4: a vertex's share w_k, or 0 below 1/256 (the vertex is left out)."""
    return np.where(w < STRUCTURE_MIN_WEIGHT, F32(0), w).astype(F32)


def structure_detail_with_gradient(st, X, Y, lvl):
    """§9 "Gradients": hi_c and its [∂/∂x, ∂/∂y] per exemplar pixel, in pistex's f32 order: per
    vertex with w_k ≠ 0, κ_k = w_k/‖w‖ and ∂κ_k = (∂p_k·‖p‖ − p_k·∂‖p‖)/‖p‖², ∂p_k =
    (γ·β^(γ−1))·∂β_k, ∂‖p‖ = (Σ_k p_k·∂p_k)/‖p‖; the bilinear slopes (∂_x, ∂_y) =
    ((d_t + r_y·(d_b − d_t))·2^-l, (bottom − top)·2^-l), d_t and d_b the rows' differences, mixed
    between levels like the values; through the flip's signed permutation; summed over the
    vertices from 0; times α.  Returns (values, gradients): lists of C arrays and C pairs."""
    nc = len(st["scale"])
    shape = np.broadcast(X, Y).shape
    zero = np.zeros(shape, dtype=F32)
    if lvl is None:
        return [zero] * nc, [[zero, zero] for _ in range(nc)]
    alpha, level, t = lvl
    width, height = st["size"]
    gamma = st["sharpness"]
    key = hash32(U32(st["seed"]))
    verts = structure_vertices(st, X, Y)
    low = verts[0][0] == verts[2][0] - 1          # the lower triangle: (i, j), (i, j+1), (i+1, j)
    low = low & (verts[0][1] == verts[2][1])
    ex = st["edge"]
    ey = ex * SQRT3 / 2.0
    da = (F32(1.0 / ex), F32(-0.5 / ey))
    db = (F32(0.0), F32(1.0 / ey))
    first = [F32(F32(-da[0]) - db[0]), F32(F32(-da[1]) - db[1])]
    lows = [first, list(db), list(da)]
    ups = [[F32(da[0] + db[0]), F32(da[1] + db[1])], [-db[0], -db[1]], [-da[0], -da[1]]]
    dbeta = [[np.where(low, lows[k][a], ups[k][a]).astype(F32) for a in range(2)] for k in range(3)]
    pw, dpw = [], []
    for k, (_, _, beta, _, _) in enumerate(verts):
        p = np.ones(shape, dtype=F32)
        for _ in range(gamma):
            p = (p * beta).astype(F32)
        q = np.ones(shape, dtype=F32)
        for _ in range(gamma - 1):
            q = (q * beta).astype(F32)
        g = (F32(gamma) * q).astype(F32)
        pw.append(p)
        dpw.append([(g * dbeta[k][a]).astype(F32) for a in range(2)])
    total = ((pw[0] + pw[1]).astype(F32) + pw[2]).astype(F32)
    w = [structure_share((p / total).astype(F32)) for p in pw]
    for k in range(3):                                  # a vertex left out has p_k = 0 there
        pw[k] = np.where(w[k] != 0, pw[k], F32(0)).astype(F32)
        dpw[k] = [np.where(w[k] != 0, d, F32(0)).astype(F32) for d in dpw[k]]
    n2 = (((pw[0] * pw[0]).astype(F32) + (pw[1] * pw[1]).astype(F32)).astype(F32)
          + (pw[2] * pw[2]).astype(F32)).astype(F32)
    norm = np.sqrt(n2).astype(F32)
    dn = []
    for a in range(2):
        s = (((pw[0] * dpw[0][a]).astype(F32) + (pw[1] * dpw[1][a]).astype(F32)).astype(F32)
             + (pw[2] * dpw[2][a]).astype(F32)).astype(F32)
        dn.append((s / norm).astype(F32))
    wn = np.sqrt((((w[0] * w[0]).astype(F32) + (w[1] * w[1]).astype(F32)).astype(F32)
                  + (w[2] * w[2]).astype(F32)).astype(F32)).astype(F32)
    acc = [zero] * nc
    dacc = [[zero, zero] for _ in range(nc)]
    for k, (a, b, beta, dx, dy) in enumerate(verts):
        live = w[k] != 0
        kk = (w[k] / wn).astype(F32)
        dk = [((((dpw[k][ax] * norm).astype(F32) - (pw[k] * dn[ax]).astype(F32)).astype(F32))
               / n2).astype(F32) for ax in range(2)]
        ux, uy, jac = structure_patch(st, key, a, b, dx, dy)
        x_k = dx_k = None
        for lv, share in ((level, None), (level + 1, t)):
            if share is not None and share == 0:
                break
            s, ds = _bilinear_with_slopes(st["mips"][lv], ux, uy, lv)
            if share is None:
                x_k, dx_k = s, ds
            else:
                keep = F32(F32(1.0) - share)
                x_k = [((keep * p).astype(F32) + (share * q).astype(F32)).astype(F32)
                       for p, q in zip(x_k, s)]
                dx_k = [[((keep * p[ax]).astype(F32) + (share * q[ax]).astype(F32)).astype(F32)
                         for ax in range(2)] for p, q in zip(dx_k, ds)]
        for c in range(nc):
            acc[c] = np.where(live, (acc[c] + (kk * x_k[c]).astype(F32)).astype(F32), acc[c])
            for ax in range(2):
                dxa = ((dx_k[c][0] * jac[0][ax]).astype(F32)
                       + (dx_k[c][1] * jac[1][ax]).astype(F32)).astype(F32)
                term = ((dk[ax] * x_k[c]).astype(F32) + (kk * dxa).astype(F32)).astype(F32)
                dacc[c][ax] = np.where(live, (dacc[c][ax] + term).astype(F32), dacc[c][ax])
    vals = [(alpha * v).astype(F32) for v in acc]
    grads = [[(alpha * g).astype(F32) for g in pair] for pair in dacc]
    return vals, grads


def _bilinear_with_slopes(img, ux, uy, lv):
    """_bilinear at level lv's coordinates of u, with its slopes per level-0 texel."""
    h, w, nc = img.shape
    inv = F32(2.0 ** -lv)
    sx = ((ux * inv).astype(F32) - F32(0.5)).astype(F32)
    sy = ((uy * inv).astype(F32) - F32(0.5)).astype(F32)
    fx, fy = np.floor(sx), np.floor(sy)
    tx, ty = (sx - fx).astype(F32), (sy - fy).astype(F32)
    x0 = np.mod(fx.astype(np.int64), w)
    y0 = np.mod(fy.astype(np.int64), h)
    x1, y1 = (x0 + 1) % w, (y0 + 1) % h
    vals, slopes = [], []
    for c in range(nc):
        plane = img[..., c]
        a, b, cc, d = plane[y0, x0], plane[y0, x1], plane[y1, x0], plane[y1, x1]
        dt = (b - a).astype(F32)
        dbm = (d - cc).astype(F32)
        top = (a + (tx * dt).astype(F32)).astype(F32)
        bottom = (cc + (tx * dbm).astype(F32)).astype(F32)
        vb = (bottom - top).astype(F32)
        vals.append((top + (ty * vb).astype(F32)).astype(F32))
        gx = ((dt + (ty * (dbm - dt).astype(F32)).astype(F32)).astype(F32) * inv).astype(F32)
        slopes.append([gx, (vb * inv).astype(F32)])
    return vals, slopes


def _bilinear(img, sx, sy):
    """§9 step 5: level image (h, w, C) read bilinearly at texel coordinates (sx, sy) (f32, texel
    centres at integers), wrapping: per channel top = a + r_x·(b − a), bottom likewise,
    top + r_y·(bottom − top), f32.  Returns a list of C arrays."""
    h, w, nc = img.shape
    fx, fy = np.floor(sx), np.floor(sy)
    tx, ty = (sx - fx).astype(F32), (sy - fy).astype(F32)
    x0 = np.mod(fx.astype(np.int64), w)
    y0 = np.mod(fy.astype(np.int64), h)
    x1, y1 = (x0 + 1) % w, (y0 + 1) % h
    out = []

    def lerp(a, b, r):
        return (a + (r * (b - a).astype(F32)).astype(F32)).astype(F32)

    for c in range(nc):
        plane = img[..., c]
        top = lerp(plane[y0, x0], plane[y0, x1], tx)
        bottom = lerp(plane[y1, x0], plane[y1, x1], tx)
        out.append(lerp(top, bottom, ty))
    return out


def structure_vertices(st, X, Y):
    """§9 steps 1–2: the three lattice vertices of each point (X, Y) (f64 exemplar pixels,
    broadcastable) as (a, b) ids (int64), their barycentric weights β (f32) and d = p − c (f32)."""
    ex = st["edge"]
    ey = ex * SQRT3 / 2.0
    bp = Y / ey
    ap = X / ex - bp / 2.0
    ap, bp = np.broadcast_arrays(ap, bp)
    fi, fj = np.floor(ap), np.floor(bp)
    i, j = fi.astype(np.int64), fj.astype(np.int64)
    fa, fb = (ap - fi).astype(F32), (bp - fj).astype(F32)
    one = F32(1.0)
    z = ((one - fa).astype(F32) - fb).astype(F32)
    low = z > 0
    verts = [
        (np.where(low, i, i + 1), np.where(low, j, j + 1), np.where(low, z, -z)),
        (np.where(low, i, i + 1), np.where(low, j + 1, j), np.where(low, fb, one - fb)),
        (np.where(low, i + 1, i), np.where(low, j, j + 1), np.where(low, fa, one - fa)),
    ]
    out = []
    for a, b, beta in verts:
        cx = np.floor(ex * (a.astype(np.float64) + b.astype(np.float64) / 2.0))
        cy = np.floor(ey * b.astype(np.float64))
        out.append((a, b, beta.astype(F32), (X - cx).astype(F32), (Y - cy).astype(F32)))
    return out


def structure_patch(st, key, a, b, dx, dy):
    """§9 step 3: where the patches of the vertices (a, b) read the detail for the points at
    (dx, dy) from their centres: (ux, uy) in level-0 texels, and ∂u/∂p (the flip's signed
    permutation) as [[∂ux/∂x, ∂ux/∂y], [∂uy/∂x, ∂uy/∂y]]."""
    width, height = st["size"]
    shape = np.shape(dx)
    zero = np.zeros(shape, dtype=F32)
    h = hash32(hash32(key ^ _u32(a)) ^ _u32(b))
    jac = [[np.ones(shape, dtype=F32), zero], [zero, np.ones(shape, dtype=F32)]]
    with np.errstate(over="ignore"):
        ox = (h % U32(width)).astype(F32)
        oy = (hash32(h + U32(1)) % U32(height)).astype(F32)
        if st["flip"]:
            f = hash32(h + U32(2)) >> U32(29)
            swap = (f & U32(1)) != 0
            dx, dy = np.where(swap, dy, dx), np.where(swap, dx, dy)
            jac = [[np.where(swap, jac[1][c], jac[0][c]) for c in range(2)],
                   [np.where(swap, jac[0][c], jac[1][c]) for c in range(2)]]
            nx, ny = (f & U32(2)) != 0, (f & U32(4)) != 0
            dx = np.where(nx, -dx, dx).astype(F32)
            jac[0] = [np.where(nx, -v, v).astype(F32) for v in jac[0]]
            dy = np.where(ny, -dy, dy).astype(F32)
            jac[1] = [np.where(ny, -v, v).astype(F32) for v in jac[1]]
    return (dx + ox).astype(F32), (dy + oy).astype(F32), jac


def structure_detail(st, X, Y, lvl):
    """§9 steps 1–6: hi_c at the points (X, Y) for the mip state `lvl` (structure_level), a list
    of f32 arrays, one per channel (None where the layer has faded out)."""
    if lvl is None:
        return None
    alpha, level, t = lvl
    width, height = st["size"]
    gamma = st["sharpness"]
    key = hash32(U32(st["seed"]))
    samples, powers = [], []
    for a, b, beta, dx, dy in structure_vertices(st, X, Y):
        ux, uy, _ = structure_patch(st, key, a, b, dx, dy)
        x_k = None
        for lv, share in ((level, None), (level + 1, t)):
            if share is not None and share == 0:
                break
            inv = F32(2.0 ** -lv)
            sx = ((ux * inv).astype(F32) - F32(0.5)).astype(F32)
            sy = ((uy * inv).astype(F32) - F32(0.5)).astype(F32)
            s = _bilinear(st["mips"][lv], sx, sy)
            if share is None:
                x_k = s
            else:
                keep = F32(F32(1.0) - share)
                x_k = [((keep * p).astype(F32) + (share * q).astype(F32)).astype(F32)
                       for p, q in zip(x_k, s)]
        p = beta
        for _ in range(gamma - 1):                                  # β^γ by repeated products
            p = (p * beta).astype(F32)
        samples.append(x_k)
        powers.append(p)
    total = ((powers[0] + powers[1]).astype(F32) + powers[2]).astype(F32)
    w = [structure_share((p / total).astype(F32)) for p in powers]
    ss = (((w[0] * w[0]).astype(F32) + (w[1] * w[1]).astype(F32)).astype(F32)
          + (w[2] * w[2]).astype(F32)).astype(F32)
    root = np.sqrt(ss).astype(F32)
    k = [(wk / root).astype(F32) for wk in w]
    out = []
    for c in range(len(samples[0])):
        acc = (((k[0] * samples[0][c]).astype(F32) + (k[1] * samples[1][c]).astype(F32))
               .astype(F32) + (k[2] * samples[2][c]).astype(F32)).astype(F32)
        out.append((alpha * acc).astype(F32))
    return out


# ---------------------------------------------------------------------------------------------
# §4 "Pixels", §5 / §6 / §7: the render
# ---------------------------------------------------------------------------------------------

def pixel_coords(count, origin, scale):
    """§4 Pixels: o + (p + 0.5)/s in f64 (not rounded), limited to ±2^52."""
    p = np.arange(count, dtype=np.float64)
    return np.clip(origin + (p + 0.5) / scale, -MAX_EVAL_COORDINATE, MAX_EVAL_COORDINATE)


class Evaluator:
    def __init__(self, model, need_3d):
        self.model = model
        self.D = 2 if model["noise"] == "isotropic" else 1       # §4
        n, n3 = model["n"], model["n3"]
        self.tile2 = make_tile(model, 2)
        self.var2 = noise_variance(self.tile2)
        self.tiles2_f64 = None                            # §2c, made by the first 2D render
        self.tiles2_f32 = None
        self.tile3_f32 = None
        self.need_3d = need_3d
        if need_3d:
            self.tile3 = make_tile(model, 3)
            r3 = autocorrelation(self.tile3)
            self.var3 = noise_variance(self.tile3, r3)
            self.tile3_f64 = self.tile3.astype(np.float64)
            self.kc = phase_coefficients(self.tile3, r3, self.var3) if model["phase_gain"] else None
        else:
            self.var3 = None
        self.offsets = [[band_offsets(model["seed"], c, i, n, n3)
                         for i in range(len(ch["weights"]))]
                        for c, ch in enumerate(model["channels"])]

    def channel_setup(self, ch, F, aa, nb, layer=None):
        """Gains and curve of one channel for a footprint F (§5, §7, §7b, §7c): the 2D and 3D
        gains, the curve, the unfaded 2D gains and the fades of nb bands (ones without §7b).
        `layer` (2D renders of format 4, §9): the channel's band gains g_ci and the detail
        variance the render leaves out (§9 "Anti-aliasing")."""
        g2, g3 = channel_gains(ch, self.var2, self.var3)
        g3_from = g2                          # §9: the solid texture takes the full 2D gains
        if layer is not None:
            g2 = (g2 * layer[0]).astype(F32)  # §9 "Band gains": f32(w_i·(1/σ_M))·g_ci
        g2_file = g2
        fade_all = fades(F, nb) if aa and F > 1 else np.ones(nb, dtype=F32)
        kind = ch["transfer"][0]
        curve = Curve(ch["transfer"][1], ch["range"]) if kind == "quantiles" else None
        if aa and F > 1:
            fade = fades(F, len(g2))
            if curve is not None:
                extra = 0.0 if layer is None else layer[1]
                fc = filtered_curve(curve, g2, fade, self.var2, ch["range"], extra)
                if fc is not None:
                    curve = fc
            g2 = (g2 * fade).astype(F32)
            g3_from = (g3_from * fade).astype(F32)
            if g3 is not None:
                g3 = (g3 * fade).astype(F32)
        if g3 is None and self.var3 is not None:
            g3 = refit_gains(g3_from, self.model, self.var2, self.var3)   # §7c, on the faded gains
        return g2, g3, curve, g2_file, fade_all

    def render(self, width, height, origin, scale, z=None, aa=True, grad=False):
        """§4 "Pixels": the (height, width, C) f32 channel values (after the transfer, §5) of a 2D
        render or of the slice at depth z (§7); with grad, also their gradients (H, W, C, 2)."""
        F = float(F32(1.0 / scale))                               # §7b footprint, f32
        nb = max(len(ch["weights"]) for ch in self.model["channels"])
        st = self.model["structure"] if z is None else None      # §9: 3D ignores the layer
        self.layer = None
        layers = [None] * len(self.model["channels"])
        if st is not None:
            self.layer = structure_level(st, F, aa)
            removed = structure_removed_variance(st, self.layer)
            layers = [(st["band_gain"][c], removed[c]) for c in range(len(layers))]
        setups = [self.channel_setup(ch, F, aa, nb, layers[c])
                  for c, ch in enumerate(self.model["channels"])]
        xs = pixel_coords(width, origin[0], scale)[None, :]       # (1, W)
        ys = pixel_coords(height, origin[1], scale)[:, None]      # (H, 1)
        zf = None if z is None else min(max(float(z), -MAX_EVAL_COORDINATE), MAX_EVAL_COORDINATE)
        rows = max(1, (1 << 16) // width)                         # bounded memory per block
        parts = [self._render_block(xs, ys[r:r + rows], zf, setups, grad)
                 for r in range(0, height, rows)]
        vals = np.concatenate([p[0] for p in parts], axis=0)
        if not grad:
            return vals, None
        return vals, np.concatenate([p[1] for p in parts], axis=0)

    def outputs(self, vals, dvals=None):
        """§6 (a photo: RGB, clamped to rgb_range) or §2d item 1 (a material: one value per map
        channel, clamped to its map's range); gradients 0 where a clamp acts (§7d)."""
        model = self.model
        nout = model["outputs"]
        out = np.zeros(vals.shape[:2] + (nout,), dtype=F32)
        dout = None if dvals is None else np.zeros(vals.shape[:2] + (nout, 2), dtype=F32)
        for c, ch in enumerate(model["channels"]):                 # Σ_c value_c · axis_c, f32
            for j in range(nout):
                out[..., j] = (out[..., j] + (ch["axis"][j] * vals[..., c]).astype(F32)).astype(F32)
                if dout is not None:
                    dout[..., j, :] = (dout[..., j, :] + (ch["axis"][j] * dvals[..., c, :])
                                       .astype(F32)).astype(F32)
        if model["maps"] is None:
            lo = hi = None
            if model["rgb_range"] is not None:
                lo, hi = model["rgb_range"][0], model["rgb_range"][1]
        else:
            lo = np.array([v for m in model["maps"] for v in m["lo"]], dtype=F32)
            hi = np.array([v for m in model["maps"] for v in m["hi"]], dtype=F32)
        if lo is not None:
            if dout is not None:
                clamped = (out < lo) | (out > hi)
                dout = np.where(clamped[..., None], F32(0.0), dout)
            out = np.minimum(np.maximum(out, lo), hi).astype(F32)
        return out, dout

    def map_layout(self):
        """The maps (name, first output, channels): a photo is one map, `albedo` (§2d)."""
        if self.model["maps"] is None:
            return [("albedo", 0, 3)]
        out, start = [], 0
        for m in self.model["maps"]:
            out.append((m["name"], start, m["channels"]))
            start += m["channels"]
        return out

    def height_weights(self):
        """§2d item 4: the height's weights per output."""
        w = np.zeros(self.model["outputs"], dtype=F32)
        layout = self.map_layout()
        pick = next((m for m in layout if m[0] == "height" and m[2] == 1), None) \
            or next((m for m in layout if m[2] == 3), None) or layout[0]
        if pick[2] == 3:
            w[pick[1]:pick[1] + 3] = np.array([0.299, 0.587, 0.114], dtype=F32)
        else:
            w[pick[1]] = F32(1.0)
        return w

    def normals(self, dout, strength, convention):
        """§2d item 4: n = normalize(−k h_x, ±k h_y, 1), f32."""
        w = self.height_weights()
        hx = np.zeros(dout.shape[:2], dtype=F32)
        hy = np.zeros(dout.shape[:2], dtype=F32)
        for j in range(len(w)):
            hx = (hx + (w[j] * dout[..., j, 0]).astype(F32)).astype(F32)
            hy = (hy + (w[j] * dout[..., j, 1]).astype(F32)).astype(F32)
        k = F32(strength)
        sign = F32(1.0) if convention == "opengl" else F32(-1.0)
        n0 = (-k * hx).astype(F32)
        n1 = ((sign * k).astype(F32) * hy).astype(F32)
        ln = np.sqrt(((n0 * n0).astype(F32) + (n1 * n1).astype(F32)).astype(F32)
                     + F32(1.0)).astype(F32)
        return np.stack([(n0 / ln).astype(F32), (n1 / ln).astype(F32),
                         (F32(1.0) / ln).astype(F32)], axis=-1)

    def band_tiles_2d(self):
        """§2c: the 2D tile of each band as f64 arrays of its f32 values: the isotropic tile N,
        or the band's own directional tile N_i."""
        if self.tiles2_f64 is None:
            iso = self.tile2.astype(np.float64)
            self.tiles2_f64 = [iso if t is self.tile2 else t.astype(np.float64)
                               for t in directional_tiles(self.model, self.tile2, self.var2)]
        return self.tiles2_f64

    def band_tiles_2d_f32(self):
        """band_tiles_2d as flat f32 arrays."""
        if self.tiles2_f32 is None:
            self.tiles2_f32 = [t.astype(F32).ravel() for t in self.band_tiles_2d()]
        return self.tiles2_f32

    def _render_block(self, xs, ys, zf, setups, grad):
        """§4, §4b, §5, §7, §2d item 2 (coherence) and §7d (gradients) on a block of rows."""
        model = self.model
        n, n3, D = model["n"], model["n3"], self.D
        height, width = ys.shape[0], xs.shape[1]
        chans = model["channels"]
        nb = max(len(ch["weights"]) for ch in chans)
        coh = model["coherence"] if zf is None else None        # §2d item 3: none in 3D
        sums = [np.zeros((height, width)) for _ in chans]
        dsums = [[np.zeros((height, width), dtype=F32)] * 2 for _ in chans]
        # the file's (unfaded) 2D gains per band and channel, and the fades of §7b
        file_gains = [[setups[c][3][i] if i < len(ch["weights"]) else F32(0.0)
                       for c, ch in enumerate(chans)] for i in range(nb)]
        fade = setups[0][4]
        for i in range(nb):
            # §4 "Splitting": the band coordinates in f64, split into shifts and f32 locals; the
            # cells read the tile coordinates, the blending lattice the locals (§4b, §7)
            ux, uy = band_coords(xs, i, D), band_coords(ys, i, D)
            s_i = float(F32(D * 2.0 ** -i))
            if zf is None:
                sx, sy = split_x(ux), split_y(uy)
                tx, ty = sx.tile(n), sy.tile(n)
                cx, cy = cells(tx, n), cells(ty, n)
                corners = up = None
                if model["tiling"] == "blend":
                    lat = lattice_2d(sx.steps, sy.steps)
                    corners = [(idx + lat[0], idy + lat[1], w)
                               for idx, idy, w in blend_corners_2d(sx.local, sy.local)]
                    up = blend_upper(sx.local, sy.local)
            else:
                sx, sy = split_axis_3d(ux), split_axis_3d(uy)
                sz = split_axis_3d(band_coords(np.array(zf), i, D))
                tx, ty, uz = sx.tile(n3), sy.tile(n3), sz.tile(n3)
                cx, cy = cells(tx, n3), cells(ty, n3)
                corners = None
                if model["solid_tiling"] == "blend":
                    lat = lattice_3d([sx.steps, sy.steps, sz.steps])
                    corners = [(idx + lat[0], idy + lat[1], idz + lat[2], w)
                               for idx, idy, idz, w in blend_corners_3d(sx.local, sy.local,
                                                                        sz.local)]
            li = coh[i] if coh is not None and i < len(coh) else None
            gains = [(setups[c][0] if zf is None else setups[c][1])[i]
                     if i < len(ch["weights"]) else F32(0.0) for c, ch in enumerate(chans)]
            need = [g != 0 for g in gains]
            if li is not None:                  # channel c reads the bands of channels e ≤ c
                need = [any(need[c] and li[c, e] != 0 for c in range(e, len(chans)))
                        for e in range(len(chans))]
            if li is not None:
                # pistex evaluates the channels in groups of three (0–2, 3–5, …): a group whose
                # channels all have gain 0 on band i reads 0 there, also in the other channels'
                # sums (§2d item 2)
                live = [any(g != 0 for g in file_gains[i][3 * (e // 3):3 * (e // 3) + 3])
                        for e in range(len(chans))]
                need = [need[e] and live[e] for e in range(len(chans))]
            band = {}
            for e, ch in enumerate(chans):
                if i >= len(ch["weights"]) or not need[e]:
                    continue
                o2, o3, salt = self.offsets[e][i]
                if zf is None:
                    tile = self.band_tiles_2d()[i]
                    if grad:
                        # §7d "Precision": the point order; the gradient per exemplar pixel
                        v, vx, vy = band_2d_point(self.band_tiles_2d_f32()[i], n, tx, ty, up,
                                                  o2, salt, corners)
                        band[e] = (v, (vx * F32(s_i)).astype(F32), (vy * F32(s_i)).astype(F32))
                    elif li is None:
                        band[e] = band_2d_f32(tile, n, cx, cy, o2, salt, corners, up)
                    else:
                        # §2d "Precision": the raster band at unit gain, faded, f32
                        num, norm = band_2d_f32(tile, n, cx, cy, o2, salt, corners, up)
                        fn = (fade[i] * norm).astype(F32)
                        band[e] = ((num * fn).astype(F32),)
                elif corners is not None:
                    if self.tile3_f32 is None:
                        self.tile3_f32 = self.tile3.ravel().astype(F32)
                    num, norm = band_3d_blend_f32(self.tile3_f32, n3, cx, cy, uz, o3, salt,
                                                  corners, self.kc)
                    band[e] = ((num * norm).astype(F32), F32(1.0))
                else:
                    band[e] = (band_3d(self.tile3_f64, n3, cx, cy, uz, o3, salt, corners,
                                       self.kc), None)
            for c in range(len(chans)):
                if gains[c] == 0:
                    continue
                if zf is not None and corners is None:
                    # periodic 3D bands: summed in f64
                    sums[c] = sums[c] + float(gains[c]) * band[c][0]
                    continue
                if li is None and not grad:
                    # §5 Precision: z += f32(band sum) · f32(g · norm), in f32, band by band
                    num, norm = band[c]
                    g = (gains[c] * norm).astype(F32)
                    sums[c] = (sums[c].astype(F32) + (num * g).astype(F32)).astype(F32)
                    continue
                if li is None:
                    parts = band[c]
                else:
                    # §2d item 2 "Precision": Σ_{e ≤ c} L_i[c][e]·band_e in increasing e, f32
                    parts = None
                    for e in range(c + 1):
                        if li[c, e] == 0 or e not in band:
                            continue
                        terms = [(li[c, e] * x).astype(F32) for x in band[e]]
                        parts = terms if parts is None else \
                            [(p + t).astype(F32) for p, t in zip(parts, terms)]
                    if parts is None:
                        continue
                # band coherence: the values' paths add the unfaded gain (the fade is in the
                # band), the gradient's the faded one
                g = file_gains[i][c] if li is not None and not grad else gains[c]
                sums[c] = (sums[c].astype(F32) + (g * parts[0]).astype(F32)).astype(F32)
                if grad:
                    dsums[c] = [(d.astype(F32) + (g * p).astype(F32)).astype(F32)
                                for d, p in zip(dsums[c], parts[1:])]
        detail = None
        if zf is None and model["structure"] is not None:
            # §9 step 6: z_c += hi_c after the bands, before the transfer curve
            if grad:                          # §9 "Gradients": the value and its gradient
                detail, ddetail = structure_detail_with_gradient(model["structure"], xs, ys,
                                                                 self.layer)
                for c in range(len(chans)):
                    dsums[c] = [(d.astype(F32) + g).astype(F32)
                                for d, g in zip(dsums[c], ddetail[c])]
            else:
                detail = structure_detail(model["structure"], xs, ys, self.layer)
        vals = np.zeros((height, width, len(chans)), dtype=F32)
        dvals = np.zeros((height, width, len(chans), 2), dtype=F32) if grad else None
        for c, ch in enumerate(chans):
            curve = setups[c][2]
            z = sums[c].astype(F32)
            if detail is not None:
                z = (z + detail[c]).astype(F32)
            if ch["transfer"][0] == "quantiles":
                value = curve(z)                # §5: z = M/σ_M = Σ g_i band_i
                slope = curve.slope(z) if grad else None
            else:
                value = (F32(ch["transfer"][1]) + z).astype(F32)
                slope = np.ones_like(value)
                if ch["range"] is not None:
                    lo, hi = ch["range"]
                    slope = np.where((value < lo) | (value > hi), F32(0.0), slope)
                    value = np.minimum(np.maximum(value, lo), hi).astype(F32)
            vals[..., c] = value
            if grad:
                dvals[..., c, :] = (slope[..., None]
                                    * np.stack(dsums[c], axis=-1)).astype(F32)
        return vals, dvals


# ---------------------------------------------------------------------------------------------
# §7c The refit of the 3D gains (files without weights_3d)
# ---------------------------------------------------------------------------------------------

LEAKAGE_TABLE = os.path.join(os.path.dirname(os.path.abspath(__file__)), os.pardir, "crates",
                             "pistex", "src", "measure", "leakage_table.txt")
_TABLE = None


def leakage_table(path=None):
    """§7c: the shipped leakage matrices, {key line: list of rows}; each entry is a line starting
    with 'Key {' and a line of b·b numbers, row-major (row = measured octave j, column = band i)."""
    global _TABLE
    if _TABLE is None:
        _TABLE = {}
        with open(path or LEAKAGE_TABLE, encoding="utf-8") as fh:
            lines = [ln.strip() for ln in fh if ln.strip() and not ln.startswith("#")]
        for key, row in zip(lines[0::2], lines[1::2]):
            nums = [float(v) for v in row.split()]
            b = int(round(math.sqrt(len(nums))))
            _TABLE[key] = [nums[j * b:(j + 1) * b] for j in range(b)]
    return _TABLE


def _kind(noise):
    return "Isotropic" if noise == "isotropic" else "CookDeRose"


def _tiling(t):
    return "Blend" if t == "blend" else "Periodic"


def plane_key(size, b, model):
    return (f"Key {{ size: [{size}, {size}], bands: {b}, noise: Plane(PlaneNoise {{ tile_size: "
            f"{model['n']}, tiling: {_tiling(model['tiling'])}, kind: {_kind(model['noise'])} }}),"
            f" window: Hann, precision: Standard }}")


def slice_key(size, b, model):
    return (f"Key {{ size: [{size}, {size}], bands: {b}, noise: Slice(SliceNoise {{ "
            f"tile_size_3d: {model['n3']}, phase_gain: {str(model['phase_gain']).lower()}, "
            f"tiling: {_tiling(model['solid_tiling'])}, kind: {_kind(model['noise'])} }}), "
            f"window: Hann, precision: Fine }}")


def nnls(a, b):
    """§7c: non-negative least squares, min |A v − b| over v ≥ 0 (Lawson & Hanson)."""
    rows, cols = a.shape
    x = np.zeros(cols)
    passive = np.zeros(cols, dtype=bool)
    tol = 1e-12 * np.linalg.norm(a) * max(np.linalg.norm(b), 1e-300)
    for _ in range(3 * cols):
        grad = a.T @ (b - a @ x)
        cand = [j for j in range(cols) if not passive[j] and grad[j] > tol]
        if not cand:
            break
        passive[max(cand, key=lambda j: grad[j])] = True
        while True:
            idx = np.flatnonzero(passive)
            z = np.linalg.lstsq(a[:, idx], b, rcond=None)[0]
            if np.all(z > 0):
                x[idx] = z
                break
            alpha = 1.0
            for c, k in enumerate(idx):
                if z[c] <= 0 and x[k] - z[c] > 0:
                    alpha = min(alpha, x[k] / (x[k] - z[c]))
            for c, k in enumerate(idx):
                x[k] += alpha * (z[c] - x[k])
                if x[k] <= 1e-15:
                    x[k] = 0.0
                    passive[k] = False
            if not passive.any():
                break
    return x


class NotSpecified(Exception):
    """What FORMAT.md leaves to the implementation."""


def refit_gains(g2, model, var2, var3):
    """§7c: the 3D gains of a channel without weights_3d, from its 2D gains g2 (f32)."""
    ratio = F32(math.sqrt(var2 / var3))
    plain = (g2 * ratio).astype(F32)
    b = min(len(g2), 10)
    if b == 0 or not np.any(g2 != 0):
        return plain
    if model["legacy_solid"]:
        raise NotSpecified("a file without `solid` refits with measured leakage (§7c)")
    if model["refit"] == 2:
        return refit_2_gains(g2, model, var2, var3, plain)
    size = 1 << min(max(b + 1, 5), 11)
    table = leakage_table()
    kp, ks = plane_key(size, b, model), slice_key(size, b, model)
    if kp not in table or ks not in table:
        raise NotSpecified("leakage of this configuration is not in the shipped table (§7c)")
    l2, l3 = np.array(table[kp]), np.array(table[ks])
    g = g2[:b].astype(np.float64)
    target = np.array([sum(l2[j][i] * g[i] ** 2 * var2 for i in range(b)) for j in range(b)])
    v0 = plain[:b].astype(np.float64) ** 2 * var3
    floor = target.max() * 1e-12
    rows, rhs = [], []
    for j in range(b):
        if target[j] > floor:
            rows.append(l3[j] / target[j])
            rhs.append(1.0)
    add_ridge_rows(rows, rhs, v0[:b], math.sqrt(0.01))
    v = nnls(np.array(rows), np.array(rhs))
    out = np.sqrt(np.maximum(v, 0.0) / var3).astype(F32)
    return np.concatenate([out, plain[b:]]).astype(F32)

def add_ridge_rows(rows, rhs, v0, ridge):
    """§7c: a row `ridge/v0_i` in column i `= ridge` for each band i with v0_i > 0."""
    for i, v in enumerate(v0):
        if v > 0:
            r = np.zeros(len(v0))
            r[i] = ridge / v
            rows.append(r)
            rhs.append(ridge)


def refit_2_gains(g2, model, var2, var3, plain):
    """§7c, refit 2: the octaves of a 1024² render, reweighted NNLS."""
    size, m = 1024, 10
    cols, b = min(len(g2), m), min(len(g2), 7)
    table = leakage_table()
    kp, ks = plane_key(size, m, model), slice_key(size, m, model)
    if kp not in table or ks not in table:
        raise NotSpecified("leakage of this configuration is not in the shipped table (§7c)")
    l2, l3 = np.array(table[kp]), np.array(table[ks])
    g = g2.astype(np.float64)
    vp = plain.astype(np.float64) ** 2 * var3
    target = np.array([sum(l2[j][i] * g[i] ** 2 * var2 for i in range(cols)) for j in range(b)])
    fixed = np.array([sum(l3[j][i] * vp[i] for i in range(b, cols)) for j in range(b)])
    floor = target.max() * 1e-12
    ridge = math.sqrt(1e-4)
    scale = target.copy()
    v = np.zeros(b)
    for _ in range(7):
        rows, rhs = [], []
        for j in range(b):
            if target[j] > floor and scale[j] > 0:
                d = math.sqrt(scale[j] * target[j])
                rows.append(l3[j][:b] / d)
                rhs.append((target[j] - fixed[j]) / d)
        add_ridge_rows(rows, rhs, vp[:b], ridge)
        v = nnls(np.array(rows), np.array(rhs))
        for j in range(b):
            s_j = fixed[j] + sum(l3[j][i] * v[i] for i in range(b))
            scale[j] = max(s_j, target[j] * 1e-3)
    out = np.sqrt(np.maximum(v, 0.0) / var3).astype(F32)
    return np.concatenate([out, plain[b:]]).astype(F32)


# ---------------------------------------------------------------------------------------------
# Output files (FORMAT.md §7e): PNG and OpenEXR readers (zlib and the standard library only)
# ---------------------------------------------------------------------------------------------

def quantise(values, bits):
    """§7e: q = round(min(max(v, 0), 1) · (2^bits − 1)) in f32, halves away from zero."""
    v = np.clip(np.asarray(values, dtype=F32), F32(0.0), F32(1.0)).astype(F32)
    scaled = (v * F32((1 << bits) - 1)).astype(F32)
    return np.floor(scaled.astype(np.float64) + 0.5).astype(np.int64)   # scaled ≥ 0: half up


def _paeth(a, b, c):
    p = a + b - c
    pa, pb, pc = abs(p - a), abs(p - b), abs(p - c)
    if pa <= pb and pa <= pc:
        return a
    return b if pb <= pc else c


def read_png(path):
    """A non-interlaced PNG of bit depth 8 or 16, grey (1), RGB (3) or RGBA (4 channels): an integer
    array (H, W, channels) and the bit depth."""
    with open(path, "rb") as fh:
        data = fh.read()
    if data[:8] != b"\x89PNG\r\n\x1a\n":
        raise ValueError("not a PNG file")
    pos, idat, ihdr = 8, [], None
    while pos < len(data):
        (length,) = struct.unpack(">I", data[pos:pos + 4])
        kind = data[pos + 4:pos + 8]
        body = data[pos + 8:pos + 8 + length]
        pos += 12 + length
        if kind == b"IHDR":
            ihdr = struct.unpack(">IIBBBBB", body)
        elif kind == b"IDAT":
            idat.append(body)
        elif kind == b"IEND":
            break
    width, height, depth, color, _, _, interlace = ihdr
    channels = {0: 1, 2: 3, 6: 4}.get(color)
    if channels is None or depth not in (8, 16) or interlace:
        raise ValueError(f"PNG colour type {color}, depth {depth}, interlace {interlace}")
    raw = zlib.decompress(b"".join(idat))
    bpp = channels * depth // 8
    stride = width * bpp
    out = np.zeros((height, stride), dtype=np.uint8)
    prev = np.zeros(stride, dtype=np.int64)
    for y in range(height):
        ftype = raw[y * (stride + 1)]
        line = np.frombuffer(raw, dtype=np.uint8, count=stride,
                             offset=y * (stride + 1) + 1).astype(np.int64)
        if ftype == 0:
            cur = line
        elif ftype == 2:
            cur = (line + prev) & 0xFF
        else:                                   # Sub, Average, Paeth: byte by byte
            cur = line.copy()
            for i in range(stride):
                a = int(cur[i - bpp]) if i >= bpp else 0
                b = int(prev[i])
                if ftype == 1:
                    cur[i] = (cur[i] + a) & 0xFF
                elif ftype == 3:
                    cur[i] = (cur[i] + (a + b) // 2) & 0xFF
                elif ftype == 4:
                    c = int(prev[i - bpp]) if i >= bpp else 0
                    cur[i] = (cur[i] + _paeth(a, b, c)) & 0xFF
                else:
                    raise ValueError(f"PNG filter {ftype}")
        out[y] = cur
        prev = cur
    if depth == 16:
        img = out.reshape(height, width * channels, 2).astype(np.int64)
        img = (img[..., 0] << 8) | img[..., 1]
    else:
        img = out.astype(np.int64)
    return img.reshape(height, width, channels), depth


def _exr_rle(data, size):
    out = bytearray()
    i = 0
    while i < len(data):
        count = struct.unpack("b", data[i:i + 1])[0]
        i += 1
        if count < 0:
            out += data[i:i - count]
            i -= count
        else:
            out += data[i:i + 1] * (count + 1)
            i += 1
    return bytes(out[:size])


def _exr_unpredict(buf):
    """The EXR predictor and byte interleaving of RLE and ZIP blocks, undone."""
    t = np.frombuffer(buf, dtype=np.uint8).astype(np.int64)
    t = (np.cumsum(t - 128) + 128 * 1) & 0xFF if len(t) else t
    # cumulative form of t[i] = t[i-1] + t[i] - 128: fix the first element's offset
    half = (len(t) + 1) // 2
    out = np.empty(len(t), dtype=np.uint8)
    out[0::2] = t[:half]
    out[1::2] = t[half:]
    return out.tobytes()


def read_exr(path):
    """A single-part OpenEXR file of 32-bit float channels (scan lines or one-level tiles,
    uncompressed, RLE, ZIPS or ZIP): a float32 array (H, W, channels) in the order R, G, B, A."""
    with open(path, "rb") as fh:
        data = fh.read()
    if struct.unpack("<I", data[:4])[0] != 20000630:
        raise ValueError("not an OpenEXR file")
    flags = struct.unpack("<I", data[4:8])[0]
    tiled = bool(flags & 0x200)
    pos, attrs = 8, {}
    while data[pos] != 0:
        end = data.index(b"\0", pos)
        name = data[pos:end].decode()
        end2 = data.index(b"\0", end + 1)
        typ = data[end + 1:end2].decode()
        (size,) = struct.unpack("<i", data[end2 + 1:end2 + 5])
        attrs[name] = (typ, data[end2 + 5:end2 + 5 + size])
        pos = end2 + 5 + size
    pos += 1
    chans, blob = [], attrs["channels"][1]
    p = 0
    while blob[p] != 0:
        end = blob.index(b"\0", p)
        ptype = struct.unpack("<i", blob[end + 1:end + 5])[0]
        if ptype != 2:
            raise ValueError("only 32-bit float channels")
        chans.append(blob[p:end].decode())
        p = end + 17
    x0, y0, x1, y1 = struct.unpack("<iiii", attrs["dataWindow"][1])
    width, height = x1 - x0 + 1, y1 - y0 + 1
    comp = attrs["compression"][1][0]
    if comp not in (0, 1, 2, 3):
        raise ValueError(f"EXR compression {comp}")
    nc = len(chans)
    img = np.zeros((height, width, nc), dtype=np.float32)

    def decode(buf, w, h):
        size = w * h * nc * 4
        if len(buf) < size:
            buf = _exr_rle(buf, size) if comp == 1 else zlib.decompress(buf)
            buf = _exr_unpredict(buf)
        a = np.frombuffer(buf[:size], dtype="<f4").reshape(h, nc, w)
        return np.transpose(a, (0, 2, 1))

    if tiled:
        tw, th, _ = struct.unpack("<IIB", attrs["tiles"][1])
        count = ((width + tw - 1) // tw) * ((height + th - 1) // th)
        offsets = struct.unpack(f"<{count}Q", data[pos:pos + 8 * count])
        for off in offsets:
            tx, ty, _, _, size = struct.unpack("<iiiii", data[off:off + 20])
            bx, by = tx * tw, ty * th
            w, h = min(tw, width - bx), min(th, height - by)
            img[by:by + h, bx:bx + w] = decode(data[off + 20:off + 20 + size], w, h)
    else:
        lines = {0: 1, 1: 1, 2: 1, 3: 16}[comp]
        count = (height + lines - 1) // lines
        offsets = struct.unpack(f"<{count}Q", data[pos:pos + 8 * count])
        for off in offsets:
            y, size = struct.unpack("<ii", data[off:off + 8])
            h = min(lines, y1 + 1 - y)
            img[y - y0:y - y0 + h] = decode(data[off + 8:off + 8 + size], width, h)
    order = [chans.index(c) for c in "RGBA" if c in chans]
    return img[:, :, order]


# ---------------------------------------------------------------------------------------------
# Command line
# ---------------------------------------------------------------------------------------------

def parse_size(s):
    parts = s.lower().split("x")
    if len(parts) == 1:
        w = h = int(parts[0])
    elif len(parts) == 2:
        w, h = int(parts[0]), int(parts[1])
    else:
        raise ValueError(s)
    if not (1 <= w <= 65536 and 1 <= h <= 65536):
        raise ValueError(s)
    return w, h


def render_file(ev, args, width, height, origin):
    """What `pistex render` writes: the RGB image of a photo (no --map), or map NAME (its
    channels) or `normal` ((n + 1)/2, §2d item 4) of `pistex render --maps NAME`."""
    want = args.map
    # a material with band coherence rendered together with its normal map takes its values from
    # the point evaluation of the normal map (§7d "Precision")
    grad = want == "normal" or (args.with_normal and args.z is None
                                and ev.model["coherence"] is not None)
    vals, dvals = ev.render(width, height, origin, args.scale, z=args.z, aa=not args.no_aa,
                            grad=grad)
    out, dout = ev.outputs(vals, dvals)
    if want is None:
        if ev.model["maps"] is not None:
            raise ValueError("a material renders with --map NAME (its maps) or --map normal")
        return out
    if want == "normal":
        nm = ev.model["normal_map"]
        strength = args.normal_strength if args.normal_strength is not None else \
            (float(nm[0]) if nm else 8.0)
        conv = args.normal_convention or (nm[1] if nm else "opengl")
        nrm = ev.normals(dout, strength, conv)
        return (F32(0.5) * (nrm + F32(1.0)).astype(F32)).astype(F32)
    for name, start, k in ev.map_layout():
        if name == want:
            return out[..., start:start + k]
    raise ValueError(f"the model has no map {want!r}")


def compare(img, ref_path, tol, share):
    """Compares our float image with REF (.npy or .exr: values; .png: quantised, §7e)."""
    ext = ref_path.lower().rsplit(".", 1)[-1]
    if ext == "png":
        ref, bits = read_png(ref_path)
        ours = quantise(img, bits)
    else:
        ref = np.load(ref_path, allow_pickle=False) if ext == "npy" else read_exr(ref_path)
        ours = img
        bits = None
    if ours.shape[2] == 1 and ref.shape[2] == 3:          # a grey map in RGB (EXR: R = G = B)
        ours = np.repeat(ours, 3, axis=2)
    if ref.shape != ours.shape:
        print(f"error: {ref_path} has shape {ref.shape}, the render {ours.shape}", file=sys.stderr)
        return 2
    diff = np.abs(ours.astype(np.float64) - ref.astype(np.float64))
    diff = np.where(np.isnan(diff), np.inf, diff)
    k = int(np.argmax(diff))
    py, px, c = np.unravel_index(k, diff.shape)
    err = float(diff.flat[k])
    where = (f"at pixel ({px}, {py}) channel {c}: ours {ours[py, px, c]:.7g}, "
             f"ref {ref[py, px, c]:.7g}")
    if bits is None:
        ok = err <= tol
        print(f"max abs diff {err:.3e} {where}; mean {float(np.mean(diff)):.3e}; "
              f"tol {tol:g}: {'OK' if ok else 'FAIL'}")
    else:
        off = np.any(diff > 0, axis=2)
        frac = float(np.mean(off))
        ok = err <= 1 and frac <= share
        print(f"{bits}-bit: max {err:.0f} LSB {where}; pixels 1 LSB off {int(off.sum())} of "
              f"{off.size} ({100 * frac:.4f}%); allowed 1 LSB on {100 * share:g}%: "
              f"{'OK' if ok else 'FAIL'}")
    return 0 if ok else 1


def main(argv=None):
    ap = argparse.ArgumentParser(description="Evaluate a pistex model file (docs/FORMAT.md).")
    ap.add_argument("model")
    ap.add_argument("-o", "--output")
    ap.add_argument("--size")
    ap.add_argument("--origin", default="0,0")
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--z", type=float)
    ap.add_argument("--no-aa", action="store_true")
    ap.add_argument("--map")
    ap.add_argument("--normal-strength", type=float)
    ap.add_argument("--normal-convention", choices=["opengl", "directx"])
    ap.add_argument("--with-normal", action="store_true")
    ap.add_argument("--compare")
    ap.add_argument("--tol", type=float, default=1e-6)
    ap.add_argument("--share", type=float, default=0.001)
    argv = list(sys.argv[1:] if argv is None else argv)
    # values such as "--origin -1e5,3" start with '-': glue them to their option for argparse
    valued = {"-o", "--output", "--size", "--origin", "--scale", "--z", "--compare", "--tol",
              "--map", "--normal-strength", "--normal-convention", "--share"}
    glued = []
    i = 0
    while i < len(argv):
        if argv[i] in valued and i + 1 < len(argv):
            glued.append(argv[i] + "=" + argv[i + 1] if argv[i].startswith("--")
                         else argv[i] + argv[i + 1])
            i += 2
        else:
            glued.append(argv[i])
            i += 1
    args = ap.parse_args(glued)
    try:
        model = load_model(args.model)
    except Exception as e:          # unreadable, not JSON, or not a valid model
        print(f"error: cannot read model {args.model}: {e}", file=sys.stderr)
        return 2
    try:
        if args.size:
            width, height = parse_size(args.size)
        else:
            width, height = model["example_size"]
        ox, oy = (float(v) for v in args.origin.split(","))
        if not args.scale > 0 or not math.isfinite(args.scale):
            raise ValueError("scale must be > 0")
        if args.map == "normal" and args.z is not None:
            raise ValueError("the normal map is 2D")
    except ValueError as e:
        print(f"error: bad argument: {e}", file=sys.stderr)
        return 2
    if args.output is None and args.compare is None:
        print("error: nothing to do: give -o OUT.npy and/or --compare REF", file=sys.stderr)
        return 2
    ev = Evaluator(model, need_3d=args.z is not None)
    try:
        img = render_file(ev, args, width, height, (ox, oy))
    except NotSpecified as e:
        print(f"not specified: {e}", file=sys.stderr)
        return 3
    except ValueError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if args.output:
        np.save(args.output, img)
    if args.compare:
        try:
            return compare(img, args.compare, args.tol, args.share)
        except (OSError, ValueError, KeyError, struct.error, zlib.error) as e:
            print(f"error: cannot read {args.compare}: {e}", file=sys.stderr)
            return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
