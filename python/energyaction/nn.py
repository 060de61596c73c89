"""float32 MLP runtime: layer-spec networks ``f(x, t, cond)`` evaluated in C++ (Eigen).

Every learned policy (flow-matching / diffusion denoisers, energy-weight MLPs) is a
:class:`Network` built from a *spec* (a list of layer dicts) plus named float32 weights. PyTorch
training code builds the identical model with :class:`TorchNetwork` (or :func:`torch_network`)
and exports it with ``TorchNetwork.export() -> (spec, weights)``.

Spec format
-----------
A network is a straight-line program over named tensors; each tensor is a batch of rows
(B × width). The spec is an ordered list of layer dicts. Each layer reads already-defined tensors
(``inputs``, a list of names) and defines one new tensor (``output``; every name is defined exactly
once). The network output is the output of the **last** layer. Every defined tensor except the
last must be read by some later layer. Keys a layer type does not list below are rejected;
omitted keys take the defaults shown.

Network inputs are declared by ``input`` layers (at most one each):

==========================================  ==============================================
``{"type": "input", "output": "x", "dim": D}``     required; ``input_dim = D >= 1``
``{"type": "input", "output": "t"}``               optional; per-row scalar time (width 1)
``{"type": "input", "output": "cond", "dim": C}``  optional; ``cond_dim = C >= 0``
==========================================  ==============================================

Layer types. Parameters are weights named ``"<name>.<param>"`` in PyTorch layout; ``name`` must
match ``[A-Za-z_][A-Za-z0-9_]*`` and be unique among parameterised layers.

- ``linear``: inputs ``[a]``; ``name``, ``in_features`` (= width(a)), ``out_features``,
  ``bias=True``. ``y = a @ W.T + b``; ``<name>.weight`` (out_features, in_features),
  ``<name>.bias`` (out_features,).
- ``relu`` | ``silu`` | ``gelu`` | ``mish``: inputs ``[a]``, elementwise. ``gelu`` is the exact
  erf form (``torch.nn.GELU()`` default); ``mish(a) = a * tanh(softplus(a))``.
- ``layer_norm``: inputs ``[a]``; ``dim`` (= width(a)), ``eps=1e-5``, ``affine=True``; ``name``
  when affine. Per-row normalisation with the biased variance (torch semantics);
  ``<name>.weight`` (dim,), ``<name>.bias`` (dim,).
- ``time_embedding``: inputs ``[a]`` (width 1, normally ``"t"``); ``dim`` (even),
  ``max_period=10000``, ``freq_shift=1``, ``time_scale=1``, ``cos_first=False``. With
  ``h = dim // 2``, ``f_k = exp(-ln(max_period) * k / (h - freq_shift))`` (k = 0..h-1; requires
  ``h > freq_shift``), ``y = [sin(time_scale * a * f), cos(time_scale * a * f)]`` (cos block
  first if ``cos_first``). ``freq_shift=1`` is Diffusion Policy's ``SinusoidalPosEmb``,
  ``freq_shift=0`` the Ho et al. / diffusers form. The frequencies are computed in float64 and
  rounded to float32.
- ``concat``: inputs ``[a, b, ...]`` (>= 2): ``y = [a, b, ...]`` along the row.
- ``add``: inputs ``[a, b, ...]`` (>= 2, equal widths): ``y = a + b + ...`` (residuals).
- ``film``: inputs ``[h, p]`` with ``width(p) = 2 * width(h)``; ``scale_offset=1``.
  ``y = h * (scale_offset + p[:, :H]) + p[:, H:]`` (scale first, then shift).
  ``scale_offset=0`` is Diffusion Policy's ``ConditionalResidualBlock1D`` form.

Every layer may carry a ``name``; for parameter-free layers it is only a label.

Example: a FiLM residual block on hidden state ``h`` with conditioning embedding ``emb``::

    {"type": "layer_norm", "name": "b0_norm", "inputs": ["h"], "output": "u0", "dim": 256},
    {"type": "linear", "name": "b0_film", "inputs": ["emb"], "output": "p0",
     "in_features": 128, "out_features": 512},
    {"type": "film", "inputs": ["u0", "p0"], "output": "u1"},
    {"type": "mish", "inputs": ["u1"], "output": "u2"},
    {"type": "linear", "name": "b0_fc", "inputs": ["u2"], "output": "u3",
     "in_features": 256, "out_features": 256},
    {"type": "add", "inputs": ["h", "u3"], "output": "h1"},

:func:`make_denoiser_spec` builds the standard MLP / residual / FiLM-residual denoisers.
"""
from __future__ import annotations

import copy
import json
import os
import tempfile
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple

import numpy as np

from . import _core

__all__ = [
    "Network",
    "torch_network",
    "make_denoiser_spec",
    "init_weights",
    "canonical_spec",
    "FILE_FORMAT",
]

#: Value of the ``__format__`` entry of a saved network file.
FILE_FORMAT = "energyaction.nn/1"

_ACTIVATIONS = ("relu", "silu", "gelu", "mish")

# Per type: the keys it accepts besides type/name/inputs/output, with their defaults.
# None = required (no default).
_TYPE_FIELDS: Dict[str, Dict[str, Any]] = {
    "input": {"dim": 0},
    "linear": {"in_features": None, "out_features": None, "bias": True},
    "relu": {},
    "silu": {},
    "gelu": {},
    "mish": {},
    "layer_norm": {"dim": None, "eps": 1e-5, "affine": True},
    "time_embedding": {"dim": None, "max_period": 10000.0, "freq_shift": 1.0, "time_scale": 1.0,
                       "cos_first": False},
    "concat": {},
    "add": {},
    "film": {"scale_offset": 1.0},
}
_INT_FIELDS = {"dim", "in_features", "out_features"}
_BOOL_FIELDS = {"bias", "affine", "cos_first"}
_FLOAT_FIELDS = {"eps", "max_period", "freq_shift", "time_scale", "scale_offset"}


def _where(i: int, layer: Mapping) -> str:
    name = layer.get("name") if isinstance(layer, Mapping) else None
    typ = layer.get("type") if isinstance(layer, Mapping) else None
    s = f"spec[{i}]"
    if isinstance(name, str) and name:
        s += f" '{name}'"
    if isinstance(typ, str):
        s += f" ({typ})"
    return s


def canonical_spec(spec: Sequence[Mapping[str, Any]]) -> List[Dict[str, Any]]:
    """Validate the keys and value types of a spec and return its canonical form.

    The canonical form is a new list of plain dicts holding ``type``, ``name`` (``""`` when
    absent), ``inputs`` (list of str), ``output`` and every field of the type with defaults
    filled in. Raises ``ValueError`` naming the layer and key on unknown types or keys, missing
    required keys, or wrongly typed values. Wiring and widths are checked by :class:`Network`.
    """
    if isinstance(spec, (str, bytes, Mapping)) or not isinstance(spec, Sequence):
        raise ValueError(f"spec: expected a list of layer dicts, got {type(spec).__name__}")
    if len(spec) == 0:
        raise ValueError("spec: expected at least one layer, got an empty list")
    out: List[Dict[str, Any]] = []
    for i, layer in enumerate(spec):
        if not isinstance(layer, Mapping):
            raise ValueError(f"spec[{i}]: expected a dict, got {type(layer).__name__}")
        where = _where(i, layer)
        typ = layer.get("type")
        if not isinstance(typ, str):
            raise ValueError(f"{where}: 'type' must be a string, got {typ!r}")
        if typ not in _TYPE_FIELDS:
            raise ValueError(f"{where}: unknown layer type '{typ}' (expected one of: {', '.join(_TYPE_FIELDS)})")
        fields = _TYPE_FIELDS[typ]
        allowed = {"type", "name", "inputs", "output", *fields}
        for key in layer:
            if key not in allowed:
                raise ValueError(f"{where}: unknown key '{key}' for a {typ} layer (allowed: {', '.join(sorted(allowed))})")
        name = layer.get("name", "")
        if not isinstance(name, str):
            raise ValueError(f"{where}: 'name' must be a string, got {name!r}")
        output = layer.get("output")
        if not isinstance(output, str) or not output:
            raise ValueError(f"{where}: 'output' must be a non-empty string, got {output!r}")
        inputs = layer.get("inputs", [])
        if isinstance(inputs, str):
            inputs = [inputs]
        if not isinstance(inputs, (list, tuple)) or not all(isinstance(s, str) for s in inputs):
            raise ValueError(f"{where}: 'inputs' must be a list of tensor names, got {inputs!r}")
        c: Dict[str, Any] = {"type": typ, "name": name, "inputs": list(inputs), "output": output}
        for key, default in fields.items():
            if key not in layer:
                if default is None:
                    raise ValueError(f"{where}: missing required key '{key}'")
                c[key] = default
                continue
            v = layer[key]
            if key in _INT_FIELDS:
                if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, np.integer)):
                    raise ValueError(f"{where}: '{key}' must be an integer, got {v!r}")
                c[key] = int(v)
            elif key in _BOOL_FIELDS:
                if not isinstance(v, (bool, np.bool_)):
                    raise ValueError(f"{where}: '{key}' must be a bool, got {v!r}")
                c[key] = bool(v)
            else:
                if isinstance(v, (bool, np.bool_)) or not isinstance(v, (int, float, np.integer, np.floating)):
                    raise ValueError(f"{where}: '{key}' must be a number, got {v!r}")
                if not np.isfinite(v):
                    raise ValueError(f"{where}: '{key}' must be finite, got {v!r}")
                c[key] = float(v)
        out.append(c)
    return out


def _param_ndims(spec: List[Dict[str, Any]]) -> Dict[str, int]:
    """Expected ndim of every parameter the spec needs."""
    nd: Dict[str, int] = {}
    for layer in spec:
        if layer["type"] == "linear":
            nd[layer["name"] + ".weight"] = 2
            if layer["bias"]:
                nd[layer["name"] + ".bias"] = 1
        elif layer["type"] == "layer_norm" and layer["affine"]:
            nd[layer["name"] + ".weight"] = 1
            nd[layer["name"] + ".bias"] = 1
    return nd


def _as_real_array(value: Any, argument: str) -> np.ndarray:
    """np.asarray with a clear error for non-numeric input; returns float32 when real."""
    try:
        a = np.asarray(value)
    except Exception as exc:  # ragged lists etc.
        raise ValueError(f"{argument}: cannot be converted to a numeric array ({exc})") from None
    if a.dtype.kind not in "fiu":
        raise ValueError(f"{argument}: expected real numbers, got dtype {a.dtype}")
    return a


def _spec_error(exc: ValueError) -> ValueError:
    """C++ validation names the spec `layers[i]`; the Python argument is `spec`."""
    msg = str(exc)
    if msg.startswith("layers"):
        msg = "spec" + msg[len("layers"):]
    return ValueError(msg)


class Network:
    """A validated float32 network evaluated by the C++ core.

    Args:
        spec: list of layer dicts (module docstring).
        weights: mapping ``"<layer name>.<param>"`` -> array (PyTorch layout: linear weight
            (out, in), vectors 1-D). Converted to float32; every required parameter must be
            present, finite and correctly shaped, and no extra entries are allowed.

    Raises:
        ValueError: naming the layer (``spec[i] 'name' (type)``) and parameter on any problem.
    """

    def __init__(self, spec: Sequence[Mapping[str, Any]], weights: Mapping[str, Any]):
        canon = canonical_spec(spec)
        if not isinstance(weights, Mapping):
            raise ValueError(f"weights: expected a dict of name -> array, got {type(weights).__name__}")
        ndims = _param_ndims(canon)
        arrays: Dict[str, np.ndarray] = {}
        for key, value in weights.items():
            if not isinstance(key, str):
                raise ValueError(f"weights: keys must be strings, got {key!r}")
            a = _as_real_array(value, f"weights['{key}']")
            expected_nd = ndims.get(key)
            if expected_nd is not None and a.ndim != expected_nd:
                raise ValueError(f"weights['{key}']: expected a {expected_nd}-D array, got shape {a.shape}")
            if expected_nd is None and a.ndim not in (1, 2):
                raise ValueError(f"weights['{key}']: expected a 1-D or 2-D array, got shape {a.shape}")
            a = np.array(a, dtype=np.float32, order="C", copy=True)
            a.setflags(write=False)
            arrays[key] = a
        core_weights = {k: (v.reshape(1, -1) if v.ndim == 1 else v) for k, v in arrays.items()}
        try:
            self._net = _core.nn.Network(canon, core_weights)
        except ValueError as exc:
            raise _spec_error(exc) from None
        self._spec = canon
        self._weights = arrays

    # ------------------------------------------------------------------ properties
    @property
    def spec(self) -> List[Dict[str, Any]]:
        """Canonical spec (a deep copy; editing it does not change the network)."""
        return copy.deepcopy(self._spec)

    @property
    def weights(self) -> Dict[str, np.ndarray]:
        """Name -> read-only float32 array (PyTorch layout)."""
        return dict(self._weights)

    @property
    def input_dim(self) -> int:
        return self._net.input_dim

    @property
    def cond_dim(self) -> int:
        return self._net.cond_dim

    @property
    def uses_time(self) -> bool:
        return self._net.uses_time

    @property
    def output_dim(self) -> int:
        return self._net.output_dim

    @property
    def num_parameters(self) -> int:
        return self._net.num_parameters

    @property
    def core(self):
        """The underlying ``energyaction._core.nn.Network`` (for C++ consumers, e.g. denoise)."""
        return self._net

    def __repr__(self) -> str:
        return (f"Network(input_dim={self.input_dim}, cond_dim={self.cond_dim}, uses_time={self.uses_time}, "
                f"output_dim={self.output_dim}, layers={len(self._spec)}, parameters={self.num_parameters})")

    # ------------------------------------------------------------------ evaluation
    def _prepare(self, x, t, cond) -> Tuple[np.ndarray, np.ndarray, np.ndarray, bool]:
        xa = _as_real_array(x, "x")
        single = xa.ndim == 1
        if single:
            xa = xa[None, :]
        if xa.ndim != 2 or xa.shape[1] != self.input_dim:
            raise ValueError(f"x: expected shape (B, {self.input_dim}) or ({self.input_dim},), got {np.shape(x)}")
        xa = np.ascontiguousarray(xa, dtype=np.float32)
        if not np.all(np.isfinite(xa)):
            raise ValueError("x: expected finite values (found NaN or Inf)")
        B = xa.shape[0]

        if self.uses_time:
            if t is None:
                raise ValueError("t: required (the network has a time input): a scalar or shape (B,)")
            ta = _as_real_array(t, "t")
            if ta.ndim == 2 and ta.shape[1] == 1:
                ta = ta[:, 0]
            if ta.ndim == 0:
                ta = np.full(B, float(ta))
            if ta.ndim != 1 or ta.shape[0] != B:
                raise ValueError(f"t: expected a scalar or shape ({B},), got {np.shape(t)}")
            ta = np.ascontiguousarray(ta, dtype=np.float32)
            if not np.all(np.isfinite(ta)):
                raise ValueError("t: expected finite values (found NaN or Inf)")
        else:
            ta = np.zeros(0, dtype=np.float32)

        if self.cond_dim > 0:
            if cond is None:
                raise ValueError(f"cond: required (cond_dim {self.cond_dim}): shape (B, {self.cond_dim}) or ({self.cond_dim},)")
            ca = _as_real_array(cond, "cond")
            if ca.ndim == 1 and ca.shape[0] == self.cond_dim:
                ca = np.broadcast_to(ca, (B, self.cond_dim))
            if ca.ndim != 2 or ca.shape != (B, self.cond_dim):
                raise ValueError(f"cond: expected shape ({B}, {self.cond_dim}) or ({self.cond_dim},), got {np.shape(cond)}")
            ca = np.ascontiguousarray(ca, dtype=np.float32)
            if not np.all(np.isfinite(ca)):
                raise ValueError("cond: expected finite values (found NaN or Inf)")
        else:
            if cond is not None and np.size(cond) != 0:
                raise ValueError(f"cond: the network takes no condition (cond_dim 0), got shape {np.shape(cond)}")
            ca = np.zeros((B, 0), dtype=np.float32)
        return xa, ta, ca, single

    def forward(self, x, t=None, cond=None) -> np.ndarray:
        """Evaluate the network.

        Args:
            x: (B, input_dim) or (input_dim,) (one row), any real dtype.
            t: per-row time, scalar or (B,); required iff ``uses_time`` (ignored otherwise).
            cond: (B, cond_dim), or (cond_dim,) broadcast to every row; required iff cond_dim > 0.

        Returns:
            float32 (B, output_dim), or (output_dim,) for a 1-D ``x``.
        """
        xa, ta, ca, single = self._prepare(x, t, cond)
        out = self._net.forward(xa, ta, ca)
        return out[0] if single else out

    __call__ = forward

    def input_vjp(self, x, t=None, cond=None, out_grad=None) -> np.ndarray:
        """Vector-Jacobian product ``d<out_grad, f(x, t, cond)>/dx``.

        Args:
            x, t, cond: as in :meth:`forward`.
            out_grad: (B, output_dim), or (output_dim,) for a 1-D ``x``.

        Returns:
            float32 (B, input_dim), or (input_dim,) for a 1-D ``x``.
        """
        xa, ta, ca, single = self._prepare(x, t, cond)
        if out_grad is None:
            raise ValueError(f"out_grad: required, shape (B, {self.output_dim})")
        ga = _as_real_array(out_grad, "out_grad")
        if single and ga.ndim == 1:
            ga = ga[None, :]
        if ga.shape != (xa.shape[0], self.output_dim):
            raise ValueError(f"out_grad: expected shape ({xa.shape[0]}, {self.output_dim}), got {np.shape(out_grad)}")
        ga = np.ascontiguousarray(ga, dtype=np.float32)
        if not np.all(np.isfinite(ga)):
            raise ValueError("out_grad: expected finite values (found NaN or Inf)")
        g = self._net.input_vjp(xa, ta, ca, ga)
        return g[0] if single else g

    # ------------------------------------------------------------------ files
    def save(self, path: str | os.PathLike) -> None:
        """Write a single ``.npz`` (exactly at ``path``): ``__format__``, ``__spec__`` (JSON) and
        one array per weight. Atomic: written to a temporary file in the same folder, then renamed."""
        path = os.fspath(path)
        folder = os.path.dirname(os.path.abspath(path))
        entries = {"__format__": np.array(FILE_FORMAT), "__spec__": np.array(json.dumps(self._spec))}
        entries.update(self._weights)
        fd, tmp = tempfile.mkstemp(prefix=".tmp-", suffix=".npz", dir=folder)
        try:
            with os.fdopen(fd, "wb") as f:
                np.savez(f, **entries)
                f.flush()
                os.fsync(f.fileno())
            os.replace(tmp, path)
        except BaseException:
            if os.path.exists(tmp):
                os.unlink(tmp)
            raise

    @classmethod
    def load(cls, path: str | os.PathLike) -> "Network":
        """Read a file written by :meth:`save`.

        Raises:
            FileNotFoundError: if ``path`` does not exist.
            ValueError: if the file is not a valid energyaction.nn network file.
        """
        path = os.fspath(path)
        if not os.path.exists(path):
            raise FileNotFoundError(path)
        try:
            data = np.load(path, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise ValueError("not an .npz archive")
            with data:
                if "__format__" not in data.files or "__spec__" not in data.files:
                    raise ValueError("missing __format__/__spec__ entries")
                fmt = str(data["__format__"][()])
                if fmt != FILE_FORMAT:
                    raise ValueError(f"format '{fmt}', expected '{FILE_FORMAT}'")
                spec = json.loads(str(data["__spec__"][()]))
                weights = {k: data[k] for k in data.files if k not in ("__format__", "__spec__")}
        except Exception as exc:  # any failure to read means: not one of our files
            raise ValueError(f"{path}: not a readable energyaction.nn network file ({type(exc).__name__}: {exc})") from None
        try:
            return cls(spec, weights)
        except ValueError as exc:
            raise ValueError(f"{path}: invalid network: {exc}") from None


def make_denoiser_spec(input_dim: int, cond_dim: int = 0, hidden: int = 256, depth: int = 4,
                       time_embed_dim: int = 32, activation: str = "mish", film: bool = False,
                       residual: bool = False, output_dim: Optional[int] = None,
                       cond_embed_dim: Optional[int] = None, time_scale: float = 1.0,
                       max_period: float = 10000.0, freq_shift: float = 1.0) -> List[Dict[str, Any]]:
    """Standard denoising-network spec ``f(x (input_dim), t, cond (cond_dim)) -> (output_dim)``.

    Parameterised layer names in brackets; ``act`` = ``activation``; absent parts (no time when
    ``time_embed_dim == 0``, no cond when ``cond_dim == 0``) are left out of the concats.

    - MLP (``film=False, residual=False``), ``depth`` linear layers:
      ``h = concat(x, temb(t), cond)``; ``depth-1`` times ``h = act([fc<i>] linear(h))`` (width
      ``hidden``); ``[out] linear -> output_dim``. E.g. depth 4, hidden 256: (in)-256-256-256-(out).
    - ``residual=True``, ``depth`` pre-LayerNorm blocks: ``h = [in] linear(concat(x, temb, cond))``;
      ``h = h + [b<i>_fc] linear(act([b<i>_norm] layer_norm(h)))``; then ``[out_norm]``
      layer_norm, act, ``[out] linear``.
    - ``film=True`` (implies residual), ``depth`` blocks: conditioning embedding
      ``e = act([emb_fc2] linear(act([emb_fc1] linear(concat(temb, cond)))))`` of width
      ``cond_embed_dim`` (default ``hidden``); ``h = [in] linear(x)``;
      ``h = h + [b<i>_fc] linear(act(film([b<i>_norm] layer_norm(h), [b<i>_film] linear(e))))``
      with ``scale_offset=1``; then as residual.

    ``temb`` = ``time_embedding`` of width ``time_embed_dim`` with ``time_scale``, ``max_period``,
    ``freq_shift`` (for a time in [0, 1] a ``time_scale`` of ~100-1000 spreads the frequencies).
    Returns the canonical spec (list of dicts).
    """
    if output_dim is not None and (isinstance(output_dim, bool) or int(output_dim) < 1):
        raise ValueError(f"output_dim: expected >= 1 or None, got {output_dim!r}")
    if cond_embed_dim is not None and (isinstance(cond_embed_dim, bool) or int(cond_embed_dim) < 1):
        raise ValueError(f"cond_embed_dim: expected >= 1 or None, got {cond_embed_dim!r}")
    try:
        raw = _core.nn.denoiser_spec(
            input_dim=int(input_dim), cond_dim=int(cond_dim),
            output_dim=0 if output_dim is None else int(output_dim), hidden=int(hidden), depth=int(depth),
            time_embed_dim=int(time_embed_dim), activation=str(activation), residual=bool(residual),
            film=bool(film), cond_embed_dim=0 if cond_embed_dim is None else int(cond_embed_dim),
            time_scale=float(time_scale), max_period=float(max_period), freq_shift=float(freq_shift))
    except TypeError as exc:
        raise ValueError(f"make_denoiser_spec: {exc}") from None
    return _canonical_from_core(raw)


def _canonical_from_core(raw) -> List[Dict[str, Any]]:
    """Core layer dicts carry every field; keep only those of each type."""
    out = []
    for d in raw:
        keep = {"type", "name", "inputs", "output", *_TYPE_FIELDS[d["type"]]}
        out.append({k: v for k, v in d.items() if k in keep})
    return canonical_spec(out)


def init_weights(spec: Sequence[Mapping[str, Any]], seed: int = 0) -> Dict[str, np.ndarray]:
    """PyTorch-default initialisation, deterministic in ``seed`` (same values as the C++
    ``ea::nn::init_weights``): linear weight and bias ~ U(-1/sqrt(in), 1/sqrt(in)),
    layer_norm weight 1 and bias 0. Returns name -> float32 array (vectors 1-D)."""
    canon = canonical_spec(spec)
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"seed: expected a non-negative integer, got {seed!r}")
    raw = _core.nn.init_weights(canon, int(seed))
    ndims = _param_ndims(canon)
    return {k: (np.asarray(v, dtype=np.float32).reshape(-1) if ndims.get(k) == 1 else np.asarray(v, dtype=np.float32))
            for k, v in raw.items()}


# ---------------------------------------------------------------------- PyTorch twin
_TORCH_CLASS = None


def _torch_network_class():
    """Build TorchNetwork on first use so that importing this module does not import torch."""
    global _TORCH_CLASS
    if _TORCH_CLASS is not None:
        return _TORCH_CLASS
    import math

    import torch
    import torch.nn.functional as F

    class TorchNetwork(torch.nn.Module):
        """PyTorch module computing exactly the function of a :class:`Network` with the same spec.

        Parameters live in ``self.layers[<layer name>]`` (``torch.nn.Linear`` /
        ``torch.nn.LayerNorm``), so ``state_dict`` keys are ``layers.<name>.weight`` etc.

        Args:
            spec: list of layer dicts (validated like :class:`Network`).
            weights: optional name -> array; when omitted, PyTorch's default initialisation
                (``torch.manual_seed`` controls it).
        """

        def __init__(self, spec: Sequence[Mapping[str, Any]], weights: Optional[Mapping[str, Any]] = None):
            super().__init__()
            canon = canonical_spec(spec)
            # Validates wiring/widths (weights from init_weights when none are given).
            Network(canon, init_weights(canon, 0) if weights is None else weights)
            self.spec = canon
            self.layers = torch.nn.ModuleDict()
            self._time_freqs: Dict[int, str] = {}
            for i, L in enumerate(canon):
                if L["type"] == "linear":
                    self.layers[L["name"]] = torch.nn.Linear(L["in_features"], L["out_features"], bias=L["bias"])
                elif L["type"] == "layer_norm":
                    mod = torch.nn.LayerNorm(L["dim"], eps=L["eps"], elementwise_affine=L["affine"])
                    if L["affine"]:
                        self.layers[L["name"]] = mod
                    else:
                        self.add_module(f"_norm{i}", mod)
                elif L["type"] == "time_embedding":
                    # Same arithmetic as the C++ core: float32 fields, float64 evaluation.
                    h = L["dim"] // 2
                    k = np.arange(h, dtype=np.float64)
                    scale, period, shift = (float(np.float32(L[f])) for f in ("time_scale", "max_period", "freq_shift"))
                    f = (scale * np.exp(-math.log(period) * k / (h - shift))).astype(np.float32)
                    buf = f"_time_freqs{i}"
                    self.register_buffer(buf, torch.from_numpy(f), persistent=False)
                    self._time_freqs[i] = buf
            if weights is not None:
                self.load_weights(weights)
            info = Network(canon, self.export()[1])
            self.input_dim = info.input_dim
            self.cond_dim = info.cond_dim
            self.uses_time = info.uses_time
            self.output_dim = info.output_dim

        def _norm(self, i: int, L: Mapping[str, Any]):
            return self.layers[L["name"]] if L["affine"] else getattr(self, f"_norm{i}")

        def load_weights(self, weights: Mapping[str, Any]) -> None:
            """Copy ``weights`` (name -> array, validated by :class:`Network`) into the parameters."""
            net = Network(self.spec, weights)
            with torch.no_grad():
                for key, value in net.weights.items():
                    layer, param = key.rsplit(".", 1)
                    getattr(self.layers[layer], param).copy_(torch.from_numpy(np.array(value)))

        def export(self) -> Tuple[List[Dict[str, Any]], Dict[str, np.ndarray]]:
            """(spec, weights) for :class:`Network` (float32 numpy copies, PyTorch layout)."""
            weights: Dict[str, np.ndarray] = {}
            for name, mod in self.layers.items():
                for param, tensor in mod.named_parameters(recurse=False):
                    weights[f"{name}.{param}"] = tensor.detach().to("cpu", torch.float32).numpy().copy()
            return copy.deepcopy(self.spec), weights

        def forward(self, x, t=None, cond=None):
            """x (B, input_dim); t (B,) or (B, 1) when the spec has a time input; cond (B, cond_dim)
            when cond_dim > 0. Returns (B, output_dim)."""
            if x.dim() != 2:
                raise ValueError(f"x: expected shape (B, {self.input_dim}), got {tuple(x.shape)}")
            B = x.shape[0]
            values: Dict[str, Any] = {}
            for i, L in enumerate(self.spec):
                typ = L["type"]
                if typ == "input":
                    if L["output"] == "x":
                        v = x
                    elif L["output"] == "t":
                        if t is None:
                            raise ValueError("t: required (the network has a time input)")
                        tt = torch.as_tensor(t, dtype=x.dtype, device=x.device)
                        v = (tt.expand(B) if tt.dim() == 0 else tt).reshape(B, 1)
                    elif L["dim"] > 0:
                        if cond is None:
                            raise ValueError(f"cond: required (cond_dim {L['dim']})")
                        v = cond
                    else:
                        v = x.new_zeros(B, 0)
                    values[L["output"]] = v
                    continue
                a = [values[n] for n in L["inputs"]]
                if typ == "linear":
                    y = self.layers[L["name"]](a[0])
                elif typ == "relu":
                    y = F.relu(a[0])
                elif typ == "silu":
                    y = F.silu(a[0])
                elif typ == "gelu":
                    y = F.gelu(a[0])
                elif typ == "mish":
                    y = F.mish(a[0])
                elif typ == "layer_norm":
                    y = self._norm(i, L)(a[0])
                elif typ == "time_embedding":
                    arg = a[0] * getattr(self, self._time_freqs[i])
                    parts = [torch.cos(arg), torch.sin(arg)] if L["cos_first"] else [torch.sin(arg), torch.cos(arg)]
                    y = torch.cat(parts, dim=-1)
                elif typ == "concat":
                    y = torch.cat(a, dim=-1)
                elif typ == "add":
                    y = a[0]
                    for b in a[1:]:
                        y = y + b
                elif typ == "film":
                    H = a[0].shape[-1]
                    y = a[0] * (L["scale_offset"] + a[1][..., :H]) + a[1][..., H:]
                else:  # canonical_spec admits only the types above
                    raise ValueError(f"spec[{i}]: unknown layer type '{typ}'")
                values[L["output"]] = y
            return values[self.spec[-1]["output"]]

    _TORCH_CLASS = TorchNetwork
    return TorchNetwork


def torch_network(spec: Sequence[Mapping[str, Any]], weights: Optional[Mapping[str, Any]] = None):
    """A :class:`TorchNetwork` for ``spec`` (with ``weights`` when given, else PyTorch default init)."""
    return _torch_network_class()(spec, weights)


def __getattr__(name: str):
    if name == "TorchNetwork":
        return _torch_network_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
