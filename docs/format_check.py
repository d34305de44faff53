#!/usr/bin/env python3
"""Independent evaluator of the pistex model file (docs/FORMAT.md, formats 1 and 2).

Written from docs/FORMAT.md alone (no pistex source), numpy and the standard library only. Its
first version showed FORMAT.md §7 lacking two facts (the blended 3D corners' depth shift and the
f32 form of the 3D skew), found by measurement against `pistex render` and now in FORMAT.md.
The directional tiles of §2c (`anisotropy`) were added from FORMAT.md alone and matched at once.
`cargo test` compares it with `pistex render` on 2D, slice and anti-aliased renders (test
`an_independent_evaluator_renders_what_pistex_renders`, max difference 1e-5).

Usage:
    format_check.py MODEL.pistex.json [-o OUT.npy] [--size W|WxH] [--origin X,Y]
                    [--scale S] [--z Z] [--no-aa] [--compare REF.npy [--tol 1e-5]]

Renders what `pistex render MODEL -o OUT.npy ...` renders: a float32 array of shape (H, W, 3), RGB.
With --compare the render is compared with REF.npy: prints the maximum absolute difference and its
pixel; exit status 0 if it is <= tol, 1 otherwise, 2 for unreadable inputs.

Section references (§) are to docs/FORMAT.md.
"""

import argparse
import json
import math
import sys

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
    """Fields table: parse and validate a format-1 or format-2 model file."""
    with open(path, "rb") as fh:
        doc = json.loads(fh.read().decode("utf-8"))
    top = {"format", "seed", "tile_size", "tile_size_3d", "tiling", "noise", "example_size",
           "channels", "rgb_range", "solid", "anisotropy"}
    _keys(doc, top, ["format", "seed", "tile_size", "tile_size_3d", "tiling", "example_size",
                     "channels"], "model")
    fmt = _int(doc["format"], "format")
    if fmt not in (1, 2):
        raise FormatError(f"format {fmt} not known")
    seed = _int(doc["seed"], "seed")
    if not 0 <= seed <= MASK64:
        raise FormatError("seed: not a 64-bit unsigned integer")
    n = _int(doc["tile_size"], "tile_size")
    n3 = _int(doc["tile_size_3d"], "tile_size_3d")
    if n % 2 or not 8 <= n <= 2048:
        raise FormatError("tile_size: must be even, 8..=2048")
    if n3 % 2 or not 8 <= n3 <= 256:
        raise FormatError("tile_size_3d: must be even, 8..=256")
    tiling = doc["tiling"]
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
    chans = doc["channels"]
    if not isinstance(chans, list) or len(chans) not in (1, 3):
        raise FormatError("channels: must have 1 or 3 entries")
    channels = []
    for c, ch in enumerate(chans):
        what = f"channels[{c}]"
        _keys(ch, {"axis", "weights", "transfer", "weights_3d", "sigma", "range"},
              ["axis", "weights", "transfer"], what)
        axis = np.array([_f32(v, what + ".axis") for v in ch["axis"]], dtype=F32)
        if axis.shape != (3,):
            raise FormatError(what + ".axis: must have 3 entries")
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
    _keys(solid, {"phase_gain", "tiling"}, [], "solid")
    phase_gain = solid.get("phase_gain", False)
    solid_tiling = solid.get("tiling", "periodic")
    if not isinstance(phase_gain, bool) or solid_tiling not in ("blend", "periodic"):
        raise FormatError("solid: phase_gain bool, tiling 'blend' or 'periodic'")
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
    return dict(format=fmt, seed=seed, n=n, n3=n3, tiling=tiling, noise=noise,
                example_size=example_size, channels=channels, rgb_range=rgb_range,
                phase_gain=phase_gain, solid_tiling=solid_tiling, anisotropy=anisotropy)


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
    """§4: u = (x − 0.5)·D·2^-i in f32 (x already f32)."""
    return ((x - F32(0.5)) * F32(D * 2.0 ** -i)).astype(F32)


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


def band_2d(tile, n, cx, cy, o2, salt, corners):
    """§4 (periodic) or §4b (blend, when `corners` is given): one 2D band's value, f64."""
    ox, oy = o2
    if corners is None:
        return band_taps_2d(tile, n, cx, cy, ox, oy)
    key = blend_key(salt)
    num = 0.0
    den = 0.0
    for idx, idy, w in corners:
        h = hash32(_u32(idx) ^ hash32(_u32(idy) ^ key))        # ids reinterpreted as u32
        hx = (h % U32(n)).astype(np.int64)
        hy = ((h >> U32(16)) % U32(n)).astype(np.int64)
        w64 = w.astype(np.float64)
        num = num + w64 * band_taps_2d(tile, n, cx, cy, ox + hx, oy + hy)
        den = den + w64 * w64
    return num / np.sqrt(den)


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


def z_fraction(h):
    """§7: the corner's depth shift dz = (hash32(h) >> 8)·2^-24, in [0, 1), exact in f32
    (hash32(h)/2^32 rounded to f32 instead is off by an ulp of v_z far from z = 0)."""
    return ((hash32(h) >> U32(8)).astype(np.float64) * 2.0 ** -24).astype(F32)


# ---------------------------------------------------------------------------------------------
# §5 A channel's value: the transfer curve (monotone cubic Hermite, Fritsch & Carlson)
# ---------------------------------------------------------------------------------------------

class Curve:
    """§5: the monotone cubic through (z_j, q_j), z_j = −2.5 + j·h, h = f32(5/(K−1)), linear tails,
    then clamped to the channel's range (if any).  Evaluated in f64."""

    def __init__(self, q, rng):
        q = np.asarray(q, dtype=np.float64)
        k = len(q)
        self.k = k
        self.q = q
        self.h = float(F32(5.0 / (k - 1)))
        self.z0 = -2.5
        h = self.h
        delta = (q[1:] - q[:-1]) / h
        m = np.empty(k)
        m[0] = delta[0]
        m[-1] = delta[-1]
        for j in range(1, k - 1):
            m[j] = 0.0 if delta[j - 1] * delta[j] <= 0 else (delta[j - 1] + delta[j]) / 2
        for j in range(k - 1):
            if delta[j] == 0:
                m[j] = 0.0
                m[j + 1] = 0.0
            else:
                a = m[j] / delta[j]
                b = m[j + 1] / delta[j]
                if a * a + b * b > 9:
                    tau = 3.0 / math.sqrt(a * a + b * b)
                    m[j] = tau * a * delta[j]
                    m[j + 1] = tau * b * delta[j]
        self.m = m
        self.range = None if rng is None else (float(rng[0]), float(rng[1]))

    def __call__(self, z):
        z = np.asarray(z, dtype=np.float64)
        q, m, h, k = self.q, self.m, self.h, self.k
        zend = self.z0 + (k - 1) * h
        s = (z - self.z0) / h
        j = np.clip(np.floor(s), 0, k - 2).astype(np.int64)
        t = s - j
        t2, t3 = t * t, t * t * t
        h00 = 2 * t3 - 3 * t2 + 1
        h10 = t3 - 2 * t2 + t
        h01 = -2 * t3 + 3 * t2
        h11 = t3 - t2
        mid = h00 * q[j] + h10 * h * m[j] + h01 * q[j + 1] + h11 * h * m[j + 1]
        out = np.where(z <= self.z0, q[0] + m[0] * (z - self.z0),
                       np.where(z >= zend, q[-1] + m[-1] * (z - zend), mid))
        if self.range is not None:
            out = np.minimum(np.maximum(out, self.range[0]), self.range[1])
        return out


def sigma_m(ch, var2):
    """§5 σ_M: the channel's `sigma`, else sqrt(σ_N² · Σ w_i²)."""
    if ch["sigma"] is not None:
        return float(ch["sigma"])
    w = ch["weights"].astype(np.float64)
    return math.sqrt(var2 * float(np.sum(w * w)))


def channel_gains(ch, var2, var3):
    """§5 / §7: the 2D gains g_i (w_i/σ_M, or w_i for Gaussian channels) and the 3D gains
    (weights_3d[i]/σ_M or weights_3d[i]; without weights_3d the plain ratio of §7), f32."""
    w = ch["weights"].astype(np.float64)
    quant = ch["transfer"][0] == "quantiles"
    sm = sigma_m(ch, var2)
    if quant:
        g2 = (w / sm if sm > 0 else np.zeros_like(w)).astype(F32)
    else:
        g2 = w.astype(F32)
    g3 = None
    if ch["weights_3d"] is not None:
        w3 = ch["weights_3d"].astype(np.float64)
        g3 = ((w3 / sm if sm > 0 else np.zeros_like(w3)) if quant else w3).astype(F32)
    return g2, g3


# ---------------------------------------------------------------------------------------------
# §7b Anti-aliased renders (frequency clamping)
# ---------------------------------------------------------------------------------------------

def fades(F, nbands):
    """§7b step 1: fade_i = min(max(2 − F/2^i, 0), 1), f32."""
    i = np.arange(nbands)
    return np.clip(F32(2.0) - (F32(F) / F32(2.0) ** i.astype(F32)).astype(F32), 0, 1).astype(F32)


def filtered_curve(curve, g2, fade, var2, rng):
    """§7b step 2: the curve averaged over the missing detail (quantile channels), or None."""
    g = g2.astype(np.float64)
    f2 = (fade * fade).astype(F32).astype(np.float64)
    v = float(np.sum(g * g * var2 * (1.0 - f2)))
    if not v > 0:
        return None
    kk = np.arange(160)
    uk = -4.0 + (kk + 0.5) * 0.05
    wk = np.exp(-uk * uk / 2)
    zj = curve.z0 + np.arange(curve.k) * curve.h
    arg = (zj[:, None] + math.sqrt(v) * uk[None, :]).astype(F32).astype(np.float64)
    qn = (curve(arg) * wk[None, :]).sum(axis=1) / wk.sum()
    qn = qn.astype(F32)
    qn = np.maximum.accumulate(qn).astype(F32)
    return Curve(qn, rng)


# ---------------------------------------------------------------------------------------------
# §4 "Pixels", §5 / §6 / §7: the render
# ---------------------------------------------------------------------------------------------

def pixel_coords(count, origin, scale):
    """§4 Pixels: o + (p + 0.5)/s in f64, rounded to f32."""
    p = np.arange(count, dtype=np.float64)
    return (origin + (p + 0.5) / scale).astype(F32)


class Evaluator:
    def __init__(self, model, need_3d):
        self.model = model
        self.D = 2 if model["noise"] == "isotropic" else 1       # §4
        n, n3 = model["n"], model["n3"]
        self.tile2 = make_tile(model, 2)
        self.var2 = noise_variance(self.tile2)
        self.tiles2_f64 = None                            # §2c, made by the first 2D render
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

    def channel_setup(self, ch, F, aa):
        """Gains and curve of one channel for a footprint F (§5, §7, §7b)."""
        g2, g3 = channel_gains(ch, self.var2, self.var3)
        kind = ch["transfer"][0]
        curve = Curve(ch["transfer"][1], ch["range"]) if kind == "quantiles" else None
        if aa and F > 1:
            fade = fades(F, len(g2))
            if curve is not None:
                fc = filtered_curve(curve, g2, fade, self.var2, ch["range"])
                if fc is not None:
                    curve = fc
            g2 = (g2 * fade).astype(F32)
            if g3 is not None:
                g3 = (g3 * fade).astype(F32)
        if g3 is None and self.var3 is not None:
            # §7: without weights_3d, the plain ratio w_i · sqrt(σ_N²(2D)/σ_N²(3D)) (pistex refits)
            g3 = (g2.astype(np.float64) * math.sqrt(self.var2 / self.var3)).astype(F32)
        return g2, g3, curve

    def render(self, width, height, origin, scale, z=None, aa=True):
        """The (height, width, 3) f32 image of §4 "Pixels": 2D, or the slice at depth z (§7)."""
        F = float(F32(1.0 / scale))                               # §7b footprint, f32
        setups = [self.channel_setup(ch, F, aa) for ch in self.model["channels"]]
        xs = pixel_coords(width, origin[0], scale)[None, :]       # (1, W)
        ys = pixel_coords(height, origin[1], scale)[:, None]      # (H, 1)
        zf = None if z is None else F32(z)
        rows = max(1, (1 << 17) // width)                         # bounded memory per block
        return np.concatenate([self._render_block(xs, ys[r:r + rows], zf, setups)
                               for r in range(0, height, rows)], axis=0)

    def band_tiles_2d(self):
        """§2c: the 2D tile of each band as f64 arrays of its f32 values: the isotropic tile N,
        or the band's own directional tile N_i."""
        if self.tiles2_f64 is None:
            iso = self.tile2.astype(np.float64)
            self.tiles2_f64 = [iso if t is self.tile2 else t.astype(np.float64)
                               for t in directional_tiles(self.model, self.tile2, self.var2)]
        return self.tiles2_f64

    def _render_block(self, xs, ys, zf, setups):
        """§4, §4b, §5, §6, §7 on a block of rows."""
        model = self.model
        n, n3, D = model["n"], model["n3"], self.D
        height, width = ys.shape[0], xs.shape[1]
        nb = max(len(ch["weights"]) for ch in model["channels"])
        sums = [np.zeros((height, width)) for _ in model["channels"]]
        for i in range(nb):
            ux, uy = band_coords(xs, i, D), band_coords(ys, i, D)
            if zf is None:
                nn = n
                cx, cy = cells(ux, n), cells(uy, n)
                corners = blend_corners_2d(ux, uy) if model["tiling"] == "blend" else None
            else:
                nn = n3
                uz = band_coords(np.array(zf, dtype=F32), i, D)
                cx, cy = cells(ux, n3), cells(uy, n3)
                corners = (blend_corners_3d(ux, uy, uz)
                           if model["solid_tiling"] == "blend" else None)
            for c, ch in enumerate(model["channels"]):
                if i >= len(ch["weights"]):
                    continue
                g2, g3, _ = setups[c]
                o2, o3, salt = self.offsets[c][i]
                if zf is None:
                    gain = g2[i]
                    if gain == 0:
                        continue
                    val = band_2d(self.band_tiles_2d()[i], nn, cx, cy, o2, salt, corners)
                else:
                    gain = g3[i]
                    if gain == 0:
                        continue
                    val = band_3d(self.tile3_f64, nn, cx, cy, uz, o3, salt, corners, self.kc)
                sums[c] = sums[c] + float(gain) * val
        rgb = np.zeros((height, width, 3))
        for c, ch in enumerate(model["channels"]):
            _, _, curve = setups[c]
            if ch["transfer"][0] == "quantiles":
                value = curve(sums[c])          # §5: z = M/σ_M = Σ g_i band_i
            else:
                value = float(ch["transfer"][1]) + sums[c]
                if ch["range"] is not None:
                    value = np.minimum(np.maximum(value, float(ch["range"][0])),
                                       float(ch["range"][1]))
            value = value.astype(F32).astype(np.float64)
            rgb += value[:, :, None] * ch["axis"].astype(np.float64)[None, None, :]   # §6
        rgb = rgb.astype(F32)
        if model["rgb_range"] is not None:
            rgb = np.minimum(np.maximum(rgb, model["rgb_range"][0]), model["rgb_range"][1])
        return rgb.astype(F32)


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


def main(argv=None):
    ap = argparse.ArgumentParser(description="Evaluate a pistex model file (docs/FORMAT.md).")
    ap.add_argument("model")
    ap.add_argument("-o", "--output")
    ap.add_argument("--size")
    ap.add_argument("--origin", default="0,0")
    ap.add_argument("--scale", type=float, default=1.0)
    ap.add_argument("--z", type=float)
    ap.add_argument("--no-aa", action="store_true")
    ap.add_argument("--compare")
    ap.add_argument("--tol", type=float, default=1e-5)
    argv = list(sys.argv[1:] if argv is None else argv)
    # values such as "--origin -1e5,3" start with '-': glue them to their option for argparse
    valued = {"-o", "--output", "--size", "--origin", "--scale", "--z", "--compare", "--tol"}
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
    except ValueError as e:
        print(f"error: bad argument: {e}", file=sys.stderr)
        return 2
    ref = None
    if args.compare:
        try:
            ref = np.load(args.compare, allow_pickle=False)
            if ref.ndim != 3 or ref.shape[2] != 3:
                raise ValueError(f"shape {ref.shape}, expected (H, W, 3)")
        except Exception as e:      # unreadable or not a (H, W, 3) .npy array
            print(f"error: cannot read {args.compare}: {e}", file=sys.stderr)
            return 2
        if ref.shape[:2] != (height, width):
            print(f"error: {args.compare} is {ref.shape[1]}x{ref.shape[0]}, "
                  f"the render is {width}x{height}", file=sys.stderr)
            return 2
    if args.output is None and ref is None:
        print("error: nothing to do: give -o OUT.npy and/or --compare REF.npy", file=sys.stderr)
        return 2
    ev = Evaluator(model, need_3d=args.z is not None)
    img = ev.render(width, height, (ox, oy), args.scale, z=args.z, aa=not args.no_aa)
    if args.output:
        np.save(args.output, img)
    if ref is not None:
        diff = np.abs(img.astype(np.float64) - ref.astype(np.float64))
        diff = np.where(np.isnan(diff), np.inf, diff)
        k = int(np.argmax(diff))
        py, px, c = np.unravel_index(k, diff.shape)
        err = float(diff.flat[k])
        print(f"max abs diff {err:.3e} at pixel ({px}, {py}) channel {c}: "
              f"ours {img[py, px, c]:.7g}, ref {ref[py, px, c]:.7g}; "
              f"mean {float(np.mean(diff)):.3e}; tol {args.tol:g}: "
              f"{'OK' if err <= args.tol else 'FAIL'}")
        return 0 if err <= args.tol else 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
