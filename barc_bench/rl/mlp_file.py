"""``barc-bench-mlp-v1``: a framework-free MLP policy file, evaluated with the protocol's exact float64 path.

Why not ONNX or TorchScript: their runtimes pick BLAS / SIMD kernels by CPU, so the same file gives actions that
differ in the last bits between machines, and a record's success and return would not re-derive bit for bit in
``barc-bench verify``. A policy in this format is plain arrays, read with ``numpy.load(allow_pickle=False)`` (no
code runs), and evaluated like our own policies (:mod:`barc_bench.rl.exact`): float64, the fixed-order dense
layer :func:`barc_bench.numerics.linear`, :func:`barc_bench.numerics.tanh`, and elementwise ``relu`` / identity
(correctly rounded in every kernel). The actions are then the same bits on every x86-64 CPU.

The file is a NumPy ``.npz`` archive with these arrays (``L`` layers, 0-based ``i``)::

    format        "barc-bench-mlp-v1" (a string array)
    activations   L strings, one of "tanh", "relu", "identity": applied after layer i (the last: usually identity)
    weight_i      (out_i, in_i) floats, the PyTorch ``nn.Linear.weight`` layout; in_0 = observation size
    bias_i        (out_i,) floats; out_{L-1} = action size
    obs_mean      optional (obs_dim,): observations are normalized as clip((obs - obs_mean) / obs_std, +-obs_clip)
    obs_std       optional (obs_dim,), positive (with obs_mean)
    obs_clip      optional positive scalar (needs obs_mean / obs_std)
    squash        optional string, "none" (default) or "tanh": applied to the last layer's output y
    act_shift     optional (act_dim,), default 0
    act_scale     optional (act_dim,), default 1: action = act_shift + act_scale * squash(y)
    act_low       optional (act_dim,): action clipped to [act_low, act_high] last (as Stable-Baselines3's predict);
                  -inf (act_low) or +inf (act_high) means no clip on that side
    act_high      optional (act_dim,), with act_low

Every array must be finite (the action bounds may be infinite); no other array may be present.

**Limits, checked from the file's headers before any array is read** (:func:`check_sizes`): a file of at
most :data:`MAX_FILE_BYTES`; at most :data:`MAX_ARRAYS` arrays, each of at most :data:`MAX_ARRAY_BYTES` as
its header declares it and as its zip entry holds it (a header that lies about its size is refused); at most
:data:`MAX_LAYERS` layers, no layer wider than :data:`MAX_WIDTH` and at most :data:`MAX_PARAMS` weights in
all. A policy within them evaluates the protocol in minutes, not hours, on one core.
"""

from __future__ import annotations

import hashlib
import io
import zipfile
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from barc_bench import numerics

FORMAT = "barc-bench-mlp-v1"
ACTIVATIONS = ("tanh", "relu", "identity")
SQUASHES = ("none", "tanh")
_VECTORS = ("obs_mean", "obs_std", "act_shift", "act_scale", "act_low", "act_high")
_OPTIONAL = (*_VECTORS, "obs_clip", "squash")


MAX_FILE_BYTES = 64 * 2**20
MAX_ARRAYS = 64
MAX_ARRAY_BYTES = 16 * 2**20
MAX_LAYERS = 16
MAX_WIDTH = 1024
MAX_PARAMS = 1_100_000  # e.g. 1024 x 1024 hidden layers: the fixed-order float64 layer costs ~1 s per 10^7 MACs


class PolicyFileError(ValueError):
    """A policy file is not a valid ``barc-bench-mlp-v1`` file; the message names the file and the problem."""


def check_sizes(path: Path, data: bytes) -> None:
    """Refuse a file whose arrays would take too much memory or compute (the module's limits), from the zip
    directory and each ``.npy`` header alone: nothing is decompressed beyond the headers."""
    if len(data) > MAX_FILE_BYTES:
        raise PolicyFileError(f"{path}: {len(data):,} bytes, more than the {MAX_FILE_BYTES:,} a policy file may have")
    try:
        archive = zipfile.ZipFile(io.BytesIO(data))
    except zipfile.BadZipFile:
        return  # not an archive: np.load says what it is
    infos = archive.infolist()
    if len(infos) > MAX_ARRAYS:
        raise PolicyFileError(f"{path}: {len(infos)} arrays, more than {MAX_ARRAYS}")
    shapes = {}
    for info in infos:
        name = info.filename.removesuffix(".npy")
        if info.file_size > MAX_ARRAY_BYTES:
            raise PolicyFileError(
                f"{path}: array {name!r} holds {info.file_size:,} bytes (at most {MAX_ARRAY_BYTES:,})"
            )
        try:
            with archive.open(info) as f:
                version = np.lib.format.read_magic(f)
                read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                shape, _, dtype = read(f, max_header_size=10_000)
                header = f.tell()
        except Exception as exc:  # noqa: BLE001 (any parse failure of a foreign header: numpy raises several kinds)
            why = str(exc).splitlines()[0] if str(exc) else type(exc).__name__
            raise PolicyFileError(f"{path}: array {name!r} has no valid .npy header ({why})") from None
        declared = int(np.prod(shape, dtype=np.int64)) * dtype.itemsize if dtype.itemsize else 0
        if declared > MAX_ARRAY_BYTES:
            raise PolicyFileError(
                f"{path}: array {name!r} declares shape {shape}, {declared:,} bytes (at most {MAX_ARRAY_BYTES:,})"
            )
        if dtype.kind != "O" and declared != info.file_size - header:
            raise PolicyFileError(
                f"{path}: array {name!r} declares {declared:,} bytes of data but holds {info.file_size - header:,}"
            )
        shapes[name] = shape
    weights = {k: s for k, s in shapes.items() if k.startswith("weight_")}
    if len(weights) > MAX_LAYERS:
        raise PolicyFileError(f"{path}: {len(weights)} layers, more than {MAX_LAYERS}")
    wide = {k: s for k, s in weights.items() if len(s) == 2 and max(s) > MAX_WIDTH}
    if wide:
        k = sorted(wide)[0]
        raise PolicyFileError(f"{path}: {k} has shape {wide[k]}: layers are at most {MAX_WIDTH} wide")
    total = sum(int(np.prod(s, dtype=np.int64)) for s in weights.values())
    if total > MAX_PARAMS:
        raise PolicyFileError(f"{path}: {total:,} weights, more than the {MAX_PARAMS:,} a policy file may have")


def _relu(x: np.ndarray) -> np.ndarray:
    out: np.ndarray = np.maximum(x, 0.0)
    return out


def _identity(x: np.ndarray) -> np.ndarray:
    return x


_APPLY: dict[str, Callable[[np.ndarray], np.ndarray]] = {"tanh": numerics.tanh, "relu": _relu, "identity": _identity}


class _Reader:
    """The arrays of a policy file, read with checks; errors name the file (``where``) and the array."""

    def __init__(self, arrays: dict[str, np.ndarray], where: str):
        self.arrays, self.where = arrays, where

    def bad(self, why: str) -> PolicyFileError:
        return PolicyFileError(f"{self.where}: {why}")

    def text(self, key: str) -> str:
        a = self.arrays[key]
        if a.dtype.kind != "U" or a.ndim != 0:
            raise self.bad(f"array {key!r} must be a string, got {a.dtype} of shape {a.shape}")
        return str(a)

    def floats(self, key: str, ndim: int, infinite: bool = False) -> np.ndarray:
        """The float array ``key`` of ``ndim`` dimensions; finite, or with ``infinite`` +-inf allowed (not NaN)."""
        if key not in self.arrays:
            raise self.bad(f"missing array {key!r}")
        a = self.arrays[key]
        if a.dtype.kind != "f" or a.ndim != ndim:
            raise self.bad(f"array {key!r} must be {ndim}-D floats, got {a.dtype} of shape {a.shape}")
        if np.isnan(a).any() or (not infinite and not np.isfinite(a).all()):
            raise self.bad(f"array {key!r} holds NaN or infinite values")
        return a.astype(np.float64)

    def vector(self, key: str, size: int) -> np.ndarray | None:
        if key not in self.arrays:
            return None
        a = self.floats(key, 1, infinite=key in ("act_low", "act_high"))  # an infinite bound: no clip that side
        if a.shape != (size,):
            raise self.bad(f"array {key!r} has shape {a.shape}, the policy needs ({size},)")
        return a


class MlpPolicy:
    """``obs (B, obs_dim) -> actions (B, act_dim)``, float64, the same bits on every CPU (see the module)."""

    def __init__(
        self,
        layers: Sequence[tuple[np.ndarray, np.ndarray]],
        activations: Sequence[str],
        obs_mean: np.ndarray | None = None,
        obs_std: np.ndarray | None = None,
        obs_clip: float | None = None,
        squash: str = "none",
        act_shift: np.ndarray | None = None,
        act_scale: np.ndarray | None = None,
        act_low: np.ndarray | None = None,
        act_high: np.ndarray | None = None,
    ):
        arrays: dict[str, Any] = {"format": np.array(FORMAT), "activations": np.array(list(activations))}
        for i, (weight, bias) in enumerate(layers):
            arrays[f"weight_{i}"], arrays[f"bias_{i}"] = np.asarray(weight), np.asarray(bias)
        named = dict(obs_mean=obs_mean, obs_std=obs_std, act_shift=act_shift, act_scale=act_scale)
        named |= dict(act_low=act_low, act_high=act_high)
        arrays |= {k: np.asarray(v) for k, v in named.items() if v is not None}
        if obs_clip is not None:
            arrays["obs_clip"] = np.asarray(obs_clip)
        if squash != "none":
            arrays["squash"] = np.array(squash)
        self._load(arrays, "policy")

    @classmethod
    def from_arrays(cls, arrays: dict[str, np.ndarray], where: str = "policy") -> MlpPolicy:
        """Check the arrays of a policy file (see the module) and build the policy; ``where`` names it in errors."""
        self = cls.__new__(cls)
        self._load(arrays, where)
        return self

    def _load(self, arrays: dict[str, np.ndarray], where: str) -> None:
        r = _Reader(arrays, where)
        if "format" not in arrays:
            raise r.bad(f"missing array 'format' (not a {FORMAT} file)")
        if r.text("format") != FORMAT:
            raise r.bad(f"format is {r.text('format')!r}, this version reads {FORMAT!r}")
        if "activations" not in arrays:
            raise r.bad("missing array 'activations'")
        acts = arrays["activations"]
        if acts.dtype.kind != "U" or acts.ndim != 1 or len(acts) == 0:
            raise r.bad(f"'activations' must be a non-empty list of strings, got {acts.dtype} of shape {acts.shape}")
        self.activations = [str(a) for a in acts]
        unknown = [a for a in self.activations if a not in ACTIVATIONS]
        if unknown:
            raise r.bad(f"unknown activation {unknown[0]!r} (known: {', '.join(ACTIVATIONS)})")
        n = len(self.activations)
        layer_keys = {f"{k}_{i}" for i in range(n) for k in ("weight", "bias")}
        extra = sorted(set(arrays) - layer_keys - {"format", "activations", *_OPTIONAL})
        if extra:
            raise r.bad(f"unknown array {extra[0]!r} ({n} activations give layers 0..{n - 1})")
        self._load_layers(r, n)
        self._load_scaling(r)

    def _load_layers(self, r: _Reader, n: int) -> None:
        self.layers: list[tuple[np.ndarray, np.ndarray]] = []
        width: int | None = None
        for i in range(n):
            weight, bias = r.floats(f"weight_{i}", 2), r.floats(f"bias_{i}", 1)
            if width is not None and weight.shape[1] != width:
                raise r.bad(f"weight_{i} takes {weight.shape[1]} inputs, layer {i - 1} gives {width}")
            if bias.shape != (weight.shape[0],):
                raise r.bad(f"bias_{i} has shape {bias.shape}, weight_{i} {weight.shape} needs ({weight.shape[0]},)")
            self.layers.append((weight.T.copy(), bias))  # (in, out) for numerics.linear
            width = weight.shape[0]
        self.obs_dim: int = self.layers[0][0].shape[0]
        self.act_dim: int = self.layers[-1][0].shape[1]  # the last layer's width

    def _load_scaling(self, r: _Reader) -> None:
        """The optional observation normalization and action mapping."""
        self.obs_mean, self.obs_std = r.vector("obs_mean", self.obs_dim), r.vector("obs_std", self.obs_dim)
        if (self.obs_mean is None) != (self.obs_std is None):
            raise r.bad("'obs_mean' and 'obs_std' come together (one is missing)")
        if self.obs_std is not None and not (self.obs_std > 0).all():
            raise r.bad("'obs_std' must be positive")
        self.obs_clip = None
        if "obs_clip" in r.arrays:
            clip = r.floats("obs_clip", 0)
            if self.obs_mean is None or not clip > 0:
                raise r.bad("'obs_clip' must be a positive number and needs 'obs_mean' / 'obs_std'")
            self.obs_clip = float(clip)
        self.squash = r.text("squash") if "squash" in r.arrays else "none"
        if self.squash not in SQUASHES:
            raise r.bad(f"unknown squash {self.squash!r} (known: {', '.join(SQUASHES)})")
        self.act_shift, self.act_scale = r.vector("act_shift", self.act_dim), r.vector("act_scale", self.act_dim)
        self.act_low, self.act_high = r.vector("act_low", self.act_dim), r.vector("act_high", self.act_dim)
        if (self.act_low is None) != (self.act_high is None):
            raise r.bad("'act_low' and 'act_high' come together (one is missing)")
        if self.act_low is not None and not (self.act_low <= self.act_high).all():
            raise r.bad("'act_low' must not exceed 'act_high'")

    def arrays(self) -> dict[str, np.ndarray]:
        """The file's arrays (float64; weights back in the (out, in) layout)."""
        out: dict[str, np.ndarray] = {"format": np.array(FORMAT), "activations": np.array(self.activations)}
        for i, (weight, bias) in enumerate(self.layers):
            out[f"weight_{i}"], out[f"bias_{i}"] = weight.T.copy(), bias
        for key in _VECTORS:
            if getattr(self, key) is not None:
                out[key] = getattr(self, key)
        if self.obs_clip is not None:
            out["obs_clip"] = np.asarray(self.obs_clip)
        if self.squash != "none":
            out["squash"] = np.array(self.squash)
        return out

    def __call__(self, obs: np.ndarray) -> np.ndarray:
        """Actions (B, act_dim) of observations (B, obs_dim); one observation (obs_dim,) gives (act_dim,)."""
        h = np.asarray(obs, dtype=np.float64)
        if h.ndim == 1 and h.shape == (self.obs_dim,):
            one: np.ndarray = self(h[None])[0]
            return one
        if h.ndim != 2 or h.shape[1] != self.obs_dim:
            raise ValueError(f"policy takes observations of shape (B, {self.obs_dim}), got {h.shape}")
        if self.obs_mean is not None:
            h = (h - self.obs_mean) / self.obs_std
            if self.obs_clip is not None:
                h = np.clip(h, -self.obs_clip, self.obs_clip)
        for (weight, bias), act in zip(self.layers, self.activations, strict=True):
            h = _APPLY[act](numerics.linear(h, weight, bias))
        if self.squash == "tanh":
            h = numerics.tanh(h)
        if self.act_scale is not None:
            h = self.act_scale * h
        if self.act_shift is not None:
            h = self.act_shift + h
        if self.act_low is not None:
            h = np.clip(h, self.act_low, self.act_high)
        return h


def save_mlp(policy: MlpPolicy, path: str | Path) -> Path:
    """Write ``policy`` as a ``barc-bench-mlp-v1`` file (``.npz``; uncompressed, so the bytes depend only on the
    arrays); returns the path."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    arrays: dict[str, Any] = policy.arrays()  # Any: mypy checks ** arrays against savez's allow_pickle too
    with open(path, "wb") as f:
        np.savez(f, **arrays)
    return path


def load_mlp(path: str | Path) -> MlpPolicy:
    """Read and check a ``barc-bench-mlp-v1`` file (no pickles: nothing in the file runs)."""
    path = Path(path)
    if not path.is_file():
        raise PolicyFileError(f"{path}: no such policy file")
    data = path.read_bytes() if path.stat().st_size <= MAX_FILE_BYTES else b"\0" * (MAX_FILE_BYTES + 1)
    check_sizes(path, data)
    try:
        npz = np.load(io.BytesIO(data), allow_pickle=False)
        if not isinstance(npz, np.lib.npyio.NpzFile):
            raise PolicyFileError(f"{path}: a single array, not a {FORMAT} file (a NumPy .npz archive)")
        with npz:
            arrays = {k: npz[k] for k in npz.files}
    except ValueError as exc:  # pickles (object arrays, pickled files) are refused by allow_pickle=False
        if isinstance(exc, PolicyFileError):
            raise
        raise PolicyFileError(f"{path}: not a {FORMAT} file ({exc})") from None
    except (OSError, EOFError, zipfile.BadZipFile) as exc:
        raise PolicyFileError(f"{path}: not a {FORMAT} file (not a NumPy .npz archive: {exc})") from None
    return MlpPolicy.from_arrays(arrays, str(path))


def file_sha256(path: str | Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# -- exporters ---------------------------------------------------------------------------------------------
def _f64(t: Any) -> np.ndarray:
    out: np.ndarray = t.detach().cpu().double().numpy()  # float32 -> float64 is exact
    return out


def _sequential_layers(net: Any, where: str) -> tuple[list[tuple[np.ndarray, np.ndarray]], list[str]]:
    """(weights, activations) of an ``nn.Sequential`` of Linear / Tanh / ReLU / Identity modules."""
    from torch import nn

    layers: list[tuple[np.ndarray, np.ndarray]] = []
    acts: list[str] = []
    kinds = {nn.Tanh: "tanh", nn.ReLU: "relu", nn.Identity: "identity"}
    for module in net:
        if isinstance(module, nn.Linear):
            if module.bias is None:
                raise PolicyFileError(f"{where}: a Linear layer without bias (export needs one)")
            layers.append((_f64(module.weight), _f64(module.bias)))
            acts.append("identity")
        elif type(module) in kinds:
            if not layers:
                raise PolicyFileError(f"{where}: an activation before the first Linear layer")
            if acts[-1] != "identity":
                raise PolicyFileError(f"{where}: two activations after one Linear layer")
            acts[-1] = kinds[type(module)]
        else:
            raise PolicyFileError(
                f"{where}: module {type(module).__name__} is not Linear, Tanh, ReLU or Identity "
                f"({FORMAT} has no such layer)"
            )
    if not layers:
        raise PolicyFileError(f"{where}: no Linear layer")
    return layers, acts


def export_sequential(net: Any, path: str | Path, **options: Any) -> Path:
    """Write a ``torch.nn.Sequential`` of Linear / Tanh / ReLU / Identity as a policy file; ``options`` are the
    optional arrays of the format (``obs_mean``, ``obs_std``, ``obs_clip``, ``squash``, ``act_shift``,
    ``act_scale``, ``act_low``, ``act_high``)."""
    layers, acts = _sequential_layers(net, type(net).__name__)
    return save_mlp(MlpPolicy(layers, acts, **options), path)


def export_sb3(model: Any, path: str | Path, vec_normalize: Any = None) -> Path:
    """Write the deterministic action of a Stable-Baselines3 PPO / A2C ``MlpPolicy`` as a policy file.

    The path is SB3's ``predict(obs, deterministic=True)``: flattened observation (normalized first as
    ``vec_normalize`` does, a ``VecNormalize`` wrapper, if given), ``mlp_extractor.policy_net``, ``action_net``
    (the Gaussian mean), then either SB3's clip of the action to the action space or, with ``squash_output``,
    tanh and the rescale to the action space."""
    from stable_baselines3.common.torch_layers import FlattenExtractor

    policy = model.policy
    where = type(policy).__name__
    if not hasattr(policy, "mlp_extractor") or not hasattr(policy, "action_net"):
        raise PolicyFileError(
            f"{where}: export_sb3 reads actor-critic policies (PPO, A2C); write other actors' layers with "
            "export_sequential"
        )
    extractor = getattr(policy, "pi_features_extractor", policy.features_extractor)
    if not isinstance(extractor, FlattenExtractor):
        raise PolicyFileError(f"{where}: features extractor {type(extractor).__name__} (only MlpPolicy's flatten)")
    space = policy.action_space
    if not hasattr(space, "low") or len(space.shape) != 1:
        raise PolicyFileError(f"{where}: action space {space} is not a 1-D Box")
    body = policy.mlp_extractor.policy_net
    layers, acts = _sequential_layers(body, f"{where}.mlp_extractor.policy_net") if len(body) else ([], [])
    head, head_acts = _sequential_layers([policy.action_net], f"{where}.action_net")
    low, high = np.asarray(space.low, dtype=np.float64), np.asarray(space.high, dtype=np.float64)
    options: dict[str, Any] = {}
    if vec_normalize is not None:
        if not getattr(vec_normalize, "norm_obs", True):
            vec_normalize = None
        else:
            rms = vec_normalize.obs_rms
            options["obs_mean"] = np.asarray(rms.mean, dtype=np.float64)
            options["obs_std"] = np.sqrt(np.asarray(rms.var, dtype=np.float64) + vec_normalize.epsilon)
            options["obs_clip"] = float(vec_normalize.clip_obs)
    if policy.squash_output:
        options.update(squash="tanh", act_shift=(high + low) / 2, act_scale=(high - low) / 2)
    else:
        options.update(act_low=low, act_high=high)
    return save_mlp(MlpPolicy(layers + head, acts + head_acts, **options), path)
