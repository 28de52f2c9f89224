#!/usr/bin/env python3
"""Rebuild a pbac actor from a pbac safetensors file and compute `pbac eval`'s actions.

    python3 tools/pbac_actor.py MODEL.safetensors OBS.csv > actions.csv   # numpy only
    python3 tools/pbac_actor.py MODEL.safetensors OBS.csv --torch         # through PyTorch

    import pbac_actor                                  # with tools/ on sys.path
    actor = pbac_actor.load("runs/.../final_model.safetensors")   # or a `pbac export` file
    actions = actor.act(obs)               # [B, act_dim] float32, as `pbac eval --observations`
    heads = actor.head_actions(obs)        # [B, heads, act_dim]: every head's own action
    module = pbac_actor.to_torch(actor)    # a torch.nn.Module computing act() (needs PyTorch)

MODEL is a run's final_model.safetensors or a `pbac export` file, of any pbac algorithm
(pbac, sac, redq, td3, drnd, bootdqnp, ben, sunrise). OBS.csv holds one observation per line,
obs_dim comma-separated numbers, no header, with the rules of `pbac eval --observations`
(apps/pbac/eval_actions.h). The output is one line per row, act_dim actions formatted "{:.9g}",
in the agent's units [-1, 1] (the env applies ctrl = action_scale * action; `pbac envs --json`
lists action_scale, e.g. 2 for pendulum).

Reading (numpy and the standard library only): the safetensors layout (8-byte little-endian
header length N, N bytes of JSON header, the raw little-endian data) is parsed and checked here,
like pbac's reader (modelio/safetensors_file.h): the structure, then the CRC-32 of the header
("pbac_header_crc32", computed over the header text with its own 8 hex digits as "00000000") and
of every tensor's bytes ("pbac_crc32.<name>"). Any mismatch is refused naming the header or the
tensor; a file without any checksum is read with a warning on stderr. The metadata format_version
must be "pbac-safetensors-1"; the actor's topology comes from actor_num_layers, actor_hidden_dim,
actor_activation and actor_layer_norm, and every actor tensor's shape is checked against it.

The actor (modelio/agent_export.h): each network is Linear(in -> W), then num_layers - 1 times
[LayerNorm(W, eps 1e-5, no affine parameters, biased variance)] -> act -> Linear, with act ReLU
or CReLU(x) = [relu(x), relu(-x)] (the next layer then has 2W inputs). The last layer holds H
heads: soft heads 2A units each (unit h*2A + j: mu_hj for j < A, log sigma_h(j-A) after; the
action of a head is tanh(mu_h), log sigma is not needed), deterministic heads A units each
(a_h = clamp(tanh(o_h), +-c)). The evaluation action is the mean over all heads (and members):

    algorithm  actor tensors       heads (H)           head action              eval action
    pbac       actor.{l}           num_critics         soft: tanh(mu_h);        mean over heads
                                                       det: clamp(tanh, 0.9999)
    sac, redq, actor.{l}           1                   tanh(mu)                 tanh(mu)
    drnd
    td3, ben   actor.{l}           1                   tanh(o)                  tanh(o)
    bootdqnp   actor.{l}           num_critics         clamp(tanh(o), 0.9999)   mean over heads
    sunrise    actor.{i}.{l}       num_members x 1     tanh(mu_i)               mean over members

Only the deterministic evaluation actions are reproduced. PBAC's soft heads with eval_action
mean_of_one_sample_per_head or mean_of_head_eval_actions, and SAC/REDQ/DRND with eval_action
sample_mean, average random samples drawn from pbac's own noise streams: act() refuses them
(UnsupportedEvalAction, exit 3) while head_actions() still gives the noise-free head actions.

Precision: the networks run in float64 on the float32 weights, and the result is rounded to
float32; pbac computes in float32, so the two agree to float32 rounding (about 1e-6 for small
networks). The torch module runs in float32 (module.double() for float64).

Exit codes of the command line, as pbac's: 2 bad arguments or observations, 3 a model file that
is refused (damaged, not a pbac actor, unsupported evaluation action) or a file that cannot be
read, 5 a non-finite weight. Every error is one line on stderr.
"""

import argparse
import json
import math
import re
import sys
import warnings
import zlib

import numpy as np

FORMAT_VERSION = "pbac-safetensors-1"
TENSOR_CRC_PREFIX = "pbac_crc32."
HEADER_CRC_KEY = "pbac_header_crc32"
MAX_HEADER_BYTES = 100_000_000  # the reference implementation's limit, as pbac's reader
LAYER_NORM_EPS = 1e-5
PAC_CLAMP = float(np.float32(0.9999))  # pbac's deterministic_clamp (a float)

# Bytes per element of the standard safetensors dtypes, and the numpy type of those numpy has.
_DTYPE_SIZES = {
    "BOOL": 1, "U8": 1, "I8": 1, "F8_E5M2": 1, "F8_E4M3": 1, "I16": 2, "U16": 2, "F16": 2,
    "BF16": 2, "I32": 4, "U32": 4, "F32": 4, "I64": 8, "U64": 8, "F64": 8,
}
_NUMPY_DTYPES = {
    "BOOL": "?", "U8": "u1", "I8": "i1", "I16": "<i2", "U16": "<u2", "F16": "<f2", "I32": "<i4",
    "U32": "<u4", "F32": "<f4", "I64": "<i8", "U64": "<u8", "F64": "<f8",
}


class ModelError(Exception):
    """A model file that cannot be used (damaged, malformed, not a pbac actor): exit 3."""

    exit_code = 3


class NonFiniteWeightError(ModelError):
    """An actor weight that is nan or inf: exit 5, as pbac's import."""

    exit_code = 5


class UnsupportedEvalAction(ModelError):
    """A stochastic evaluation action, which this loader does not reproduce: exit 3."""


class ObservationError(Exception):
    """Bad observations (exit 2), or an observations file that cannot be read (exit 3)."""

    def __init__(self, message, exit_code=2):
        super().__init__(message)
        self.exit_code = exit_code


# ---------------------------------------------------------------------------------------------
# safetensors

def _no_duplicate_keys(pairs):
    keys = set()
    for key, _ in pairs:
        if key in keys:
            raise ValueError(f"header repeats the key '{key}'")
        keys.add(key)
    return dict(pairs)


def _no_constants(name):
    raise ValueError(f"{name} is not JSON")


def _is_count(value):
    return isinstance(value, int) and not isinstance(value, bool) and value >= 0


def read_safetensors(path):
    """Reads and checks a safetensors file.

    Returns (tensors, metadata, checksummed): tensors maps every name to a read-only numpy array
    of its dtype (little-endian) and shape; metadata is __metadata__ without the checksum
    entries; checksummed is whether the file carried checksums (all of which matched). Raises
    ModelError "<path>: <problem>" for an unreadable, malformed or damaged file.
    """
    def refuse(problem):
        raise ModelError(f"{path}: {problem}")

    try:
        with open(path, "rb") as f:
            raw = f.read()
    except OSError as e:
        refuse(f"cannot open safetensors file: {e.strerror}")
    if len(raw) < 8:
        refuse(f"file is {len(raw)} bytes, shorter than the 8-byte safetensors header length")
    n = int.from_bytes(raw[:8], "little")
    if n > len(raw) - 8:
        refuse(f"header length {n} exceeds the {len(raw) - 8} bytes that follow it "
               "(truncated or not a safetensors file)")
    if n > MAX_HEADER_BYTES:
        refuse(f"header length {n} exceeds the 100 MB limit")
    header_bytes = raw[8:8 + n]
    data = memoryview(raw)[8 + n:]
    if header_bytes[:1] != b"{":
        refuse("header does not start with '{'")
    try:
        header = json.loads(header_bytes.decode("utf-8"), object_pairs_hook=_no_duplicate_keys,
                            parse_constant=_no_constants)
    except (UnicodeDecodeError, ValueError) as e:
        refuse(f"header is not valid JSON: {e}")
    if not isinstance(header, dict):
        refuse("header is not a JSON object")

    metadata = {}
    infos = {}
    for name, entry in header.items():
        if name == "__metadata__":
            if not isinstance(entry, dict):
                refuse("__metadata__ is not a JSON object")
            for key, value in entry.items():
                if not isinstance(value, str):
                    refuse(f"__metadata__ value of '{key}' is not a string")
                metadata[key] = value
            continue
        if not isinstance(entry, dict) or set(entry) != {"dtype", "shape", "data_offsets"}:
            refuse(f"tensor '{name}': entry is not exactly {{dtype, shape, data_offsets}}")
        dtype, shape, offsets = entry["dtype"], entry["shape"], entry["data_offsets"]
        if dtype not in _DTYPE_SIZES:
            refuse(f"tensor '{name}' has unknown dtype \"{dtype}\"")
        if not isinstance(shape, list) or not all(_is_count(d) for d in shape):
            refuse(f"tensor '{name}': shape {shape} is not a list of integers >= 0")
        if (not isinstance(offsets, list) or len(offsets) != 2
                or not all(_is_count(o) for o in offsets)):
            refuse(f"tensor '{name}': data_offsets missing or not two integers >= 0")
        begin, end = offsets
        if begin > end or end > len(data):
            refuse(f"tensor '{name}': data_offsets [{begin}, {end}] do not lie in the "
                   f"{len(data)}-byte data section")
        if end - begin != math.prod(shape) * _DTYPE_SIZES[dtype]:
            refuse(f"tensor '{name}': data_offsets [{begin}, {end}] hold {end - begin} bytes, "
                   f"but {dtype} {shape} needs {math.prod(shape) * _DTYPE_SIZES[dtype]}")
        infos[name] = (dtype, shape, begin, end)

    # Contiguous, no gaps or overlaps, covering the whole data section.
    position = 0
    names = sorted(infos, key=lambda k: (infos[k][2], infos[k][3]))
    for name in names:
        begin, end = infos[name][2], infos[name][3]
        if begin != position:
            refuse(f"tensor '{name}' starts at data offset {begin}, expected {position} "
                   "(a gap or an overlap)")
        position = end
    if position != len(data):
        refuse(f"{len(data) - position} bytes at the end of the data section belong to no tensor")

    # Checksums, after the structure (as pbac's reader).
    tensor_crcs = {k[len(TENSOR_CRC_PREFIX):]: v for k, v in metadata.items()
                   if k.startswith(TENSOR_CRC_PREFIX)}
    header_crc = metadata.get(HEADER_CRC_KEY)
    metadata = {k: v for k, v in metadata.items()
                if not k.startswith(TENSOR_CRC_PREFIX) and k != HEADER_CRC_KEY}
    checksummed = bool(tensor_crcs) or header_crc is not None
    if checksummed:
        needle = f'"{HEADER_CRC_KEY}":"'.encode()
        at = header_bytes.find(needle)
        if header_crc is None or at < 0 or at + len(needle) + 8 > len(header_bytes):
            refuse(f"header checksum ({HEADER_CRC_KEY}) missing while the tensors have theirs: "
                   "the header is damaged")
        at += len(needle)
        zeroed = header_bytes[:at] + b"00000000" + header_bytes[at + 8:]
        actual = f"{zlib.crc32(zeroed):08x}"
        if header_crc != actual:
            refuse(f"header checksum mismatch (the file says {header_crc}, its header gives "
                   f"{actual}): the header is damaged")
        for name in names:
            if name not in tensor_crcs:
                refuse(f"tensor '{name}' has no checksum")
            begin, end = infos[name][2], infos[name][3]
            actual = f"{zlib.crc32(data[begin:end]):08x}"
            if tensor_crcs[name] != actual:
                refuse(f"tensor '{name}': checksum mismatch (the file says {tensor_crcs[name]}, "
                       f"its data gives {actual}): the tensor's data is damaged")
        extra = sorted(set(tensor_crcs) - set(infos))
        if extra:
            refuse(f"checksum for a tensor '{extra[0]}' the file does not have")
    else:
        warnings.warn(f"{path}: no checksums (written by a pbac before they were stored): its "
                      "data cannot be verified")

    tensors = {}
    for name, (dtype, shape, begin, end) in infos.items():
        if dtype in _NUMPY_DTYPES:
            tensors[name] = np.frombuffer(data[begin:end], _NUMPY_DTYPES[dtype]).reshape(shape)
        else:  # BF16, F8_*: numpy has no such type; their raw bytes (an actor has none)
            tensors[name] = np.frombuffer(data[begin:end], np.uint8)
    return tensors, metadata, checksummed


# ---------------------------------------------------------------------------------------------
# The actor

# algorithm -> (head kind, deterministic clamp, heads key in the metadata or None for 1,
#               members key or None for a single network)
_ALGORITHMS = {
    "pbac": (None, PAC_CLAMP, "num_critics", None),  # kind from metadata actor_kind
    "sac": ("soft", None, None, None),
    "redq": ("soft", None, None, None),
    "drnd": ("soft", None, None, None),
    "td3": ("det", 1.0, None, None),
    "ben": ("det", 1.0, None, None),
    "bootdqnp": ("det", PAC_CLAMP, "num_critics", None),
    "sunrise": ("soft", None, None, "num_members"),
}

# The evaluation actions (metadata eval_action) that are the mean of the head means.
_DETERMINISTIC_EVAL_ACTIONS = {"pbac": {"mean_of_head_means"}, "sac": {"mean"},
                               "redq": {"mean"}, "drnd": {"mean"}}


class PbacActor:
    """The actor of a pbac safetensors file (see the module's docstring).

    Attributes: algorithm, obs_dim, act_dim, kind ("soft" | "det"), clamp (det heads' bound),
    num_members, num_heads (per member), num_layers, hidden_dim, crelu, layer_norm,
    eval_action (the metadata's, or None), metadata (without checksums), checksummed, and
    members: per member the list of (weight [out, in], bias [out]) float32 arrays.
    unsupported_reason is None when act() reproduces pbac eval, else why it cannot.
    """

    def __init__(self, path):
        self.path = str(path)
        tensors, meta, self.checksummed = read_safetensors(path)
        self.metadata = meta

        def refuse(problem):
            raise ModelError(f"{path}: {problem}")

        def meta_value(key):
            if key not in meta:
                refuse(f"metadata has no {key}")
            return meta[key]

        def meta_int(key, minimum=1):
            text = meta_value(key)
            if not re.fullmatch(r"[0-9]+", text) or int(text) < minimum:
                refuse(f"metadata {key} is \"{text}\", expected an integer >= {minimum}")
            return int(text)

        if meta.get("format_version") != FORMAT_VERSION:
            refuse(f"metadata format_version is {json.dumps(meta.get('format_version'))}, "
                   f"expected \"{FORMAT_VERSION}\" (not a pbac export?)")
        self.algorithm = meta_value("algorithm")
        if self.algorithm not in _ALGORITHMS:
            refuse(f"unknown algorithm \"{self.algorithm}\" (this loader knows "
                   f"{', '.join(_ALGORITHMS)})")
        kind, clamp, heads_key, members_key = _ALGORITHMS[self.algorithm]
        if kind is None:  # pbac: soft or deterministic heads
            kind = meta_value("actor_kind")
            if kind not in ("soft", "det"):
                refuse(f"metadata actor_kind is \"{kind}\", expected soft or det")
        self.kind = kind
        self.clamp = clamp if kind == "det" else None
        self.obs_dim = meta_int("obs_dim")
        self.act_dim = meta_int("act_dim")
        self.num_heads = meta_int(heads_key) if heads_key else 1
        self.num_members = meta_int(members_key) if members_key else 1
        self.num_layers = meta_int("actor_num_layers")
        self.hidden_dim = meta_int("actor_hidden_dim")
        activation = meta_value("actor_activation")
        layer_norm = meta_value("actor_layer_norm")
        if activation not in ("crelu", "relu"):
            refuse(f"metadata actor_activation is \"{activation}\", expected crelu or relu")
        if layer_norm not in ("true", "false"):
            refuse(f"metadata actor_layer_norm is \"{layer_norm}\", expected true or false")
        self.crelu = activation == "crelu"
        self.layer_norm = layer_norm == "true"
        self.eval_action = meta.get("eval_action")

        per_head = 2 * self.act_dim if kind == "soft" else self.act_dim
        width_in = (2 if self.crelu else 1) * self.hidden_dim
        self.members = []
        expected = set()
        for m in range(self.num_members):
            prefix = f"actor.{m}" if members_key else "actor"
            layers = []
            for l in range(self.num_layers):
                rows = self.num_heads * per_head if l == self.num_layers - 1 else self.hidden_dim
                cols = self.obs_dim if l == 0 else width_in
                w = self._tensor(tensors, f"{prefix}.{l}.weight", [rows, cols])
                b = self._tensor(tensors, f"{prefix}.{l}.bias", [rows])
                layers.append((w, b))
                expected.update((f"{prefix}.{l}.weight", f"{prefix}.{l}.bias"))
            self.members.append(layers)
        extra = sorted(k for k in tensors if k.startswith("actor.") and k not in expected)
        if extra:
            refuse(f"unexpected tensor '{extra[0]}' for a {self.algorithm} actor of "
                   f"{self.num_layers} layers")
        self._members64 = [[(w.astype(np.float64), b.astype(np.float64)) for w, b in layers]
                           for layers in self.members]

        self.unsupported_reason = None
        if kind == "soft" and self.algorithm in _DETERMINISTIC_EVAL_ACTIONS:
            allowed = _DETERMINISTIC_EVAL_ACTIONS[self.algorithm]
            if self.eval_action is None:
                refuse("metadata has no eval_action (which evaluation action pbac uses)")
            if self.eval_action not in allowed:
                self.unsupported_reason = (
                    f"{path}: eval_action \"{self.eval_action}\" of this {self.algorithm} model "
                    "averages random samples of pbac's noise streams, which this loader does "
                    f"not reproduce (only {' / '.join(sorted(allowed))}); head_actions() gives "
                    "the noise-free head actions")

    def _tensor(self, tensors, name, shape):
        if name not in tensors:
            raise ModelError(f"{self.path}: missing tensor '{name}'")
        t = tensors[name]
        if t.dtype != np.dtype("<f4"):
            raise ModelError(f"{self.path}: tensor '{name}' has dtype {t.dtype}, expected F32")
        if list(t.shape) != shape:
            raise ModelError(f"{self.path}: tensor '{name}' has shape {list(t.shape)}, expected "
                             f"{shape} (from the metadata's dims and actor topology)")
        bad = np.flatnonzero(~np.isfinite(t))
        if bad.size:
            i = int(bad[0])
            value = t.reshape(-1)[i]
            where = f" (row {i // shape[1]}, column {i % shape[1]})" if len(shape) == 2 else ""
            text = "nan" if np.isnan(value) else ("inf" if value > 0 else "-inf")
            raise NonFiniteWeightError(f"{self.path}: tensor '{name}' holds {text} at element "
                                       f"{i}{where}: a model with non-finite weights cannot act")
        return np.array(t, dtype=np.float32)  # a writable copy

    def _observations(self, obs):
        x = np.asarray(obs, dtype=np.float64)
        if x.ndim != 2 or x.shape[1] != self.obs_dim:
            raise ValueError(f"observations of shape {list(np.shape(obs))}, expected "
                             f"[rows, {self.obs_dim}]")
        x = x.astype(np.float32)  # the agent's input type
        if not np.all(np.isfinite(x)):
            raise ValueError("observations must be finite (as float32)")
        return x.astype(np.float64)

    def _forward(self, layers, x):
        h = x
        for l, (w, b) in enumerate(layers):
            h = h @ w.T + b
            if l < len(layers) - 1:
                if self.layer_norm:
                    mean = h.mean(axis=-1, keepdims=True)
                    var = np.square(h - mean).mean(axis=-1, keepdims=True)  # biased
                    h = (h - mean) / np.sqrt(var + LAYER_NORM_EPS)
                h = np.concatenate([np.maximum(h, 0), np.maximum(-h, 0)], axis=-1) \
                    if self.crelu else np.maximum(h, 0)
        return h

    def head_actions(self, obs):
        """Every head's deterministic action, float64 [B, num_members * num_heads, act_dim]
        (member-major; without B for one [obs_dim] row): tanh(mu_h) for soft heads,
        clamp(tanh(o_h), +-clamp) for det heads."""
        if np.ndim(obs) == 1:
            return self.head_actions(np.asarray(obs)[None, :])[0]
        x = self._observations(obs)
        per_head = 2 * self.act_dim if self.kind == "soft" else self.act_dim
        heads = []
        for layers in self._members64:
            out = self._forward(layers, x).reshape(len(x), self.num_heads, per_head)
            a = np.tanh(out[:, :, :self.act_dim])
            if self.kind == "det":
                a = np.clip(a, -self.clamp, self.clamp)
            heads.append(a)
        return np.concatenate(heads, axis=1)

    def act(self, obs):
        """pbac eval's action for obs [B, obs_dim]: float32 [B, act_dim] ([act_dim] for one
        [obs_dim] row), the mean over heads and members of head_actions(). Raises
        UnsupportedEvalAction for a stochastic evaluation action (see the module's
        docstring)."""
        if self.unsupported_reason:
            raise UnsupportedEvalAction(self.unsupported_reason)
        return self.head_actions(obs).mean(axis=-2).astype(np.float32)


def load(path):
    """The PbacActor of a pbac safetensors file (raises ModelError when it is refused)."""
    return PbacActor(path)


def to_torch(actor):
    """A torch.nn.Module (eval mode, float32) whose forward(obs [..., obs_dim]) returns
    actor.act(obs) as a tensor [..., act_dim]: per member an nn.Sequential of nn.Linear,
    nn.LayerNorm(elementwise_affine=False) and ReLU / CReLU, then the heads' tanh (and clamp)
    and their mean. Raises ImportError when PyTorch is not importable and
    UnsupportedEvalAction as act() does."""
    import torch  # optional: only this function needs PyTorch

    if actor.unsupported_reason:
        raise UnsupportedEvalAction(actor.unsupported_reason)
    nn = torch.nn

    class CReLU(nn.Module):
        def forward(self, x):
            return torch.cat([torch.relu(x), torch.relu(-x)], dim=-1)

    def mlp(layers):
        modules = []
        for l, (w, b) in enumerate(layers):
            linear = nn.Linear(w.shape[1], w.shape[0])
            linear.load_state_dict({"weight": torch.from_numpy(w), "bias": torch.from_numpy(b)})
            modules.append(linear)
            if l < len(layers) - 1:
                if actor.layer_norm:
                    modules.append(nn.LayerNorm(w.shape[0], eps=LAYER_NORM_EPS,
                                                elementwise_affine=False))
                modules.append(CReLU() if actor.crelu else nn.ReLU())
        return nn.Sequential(*modules)

    per_head = 2 * actor.act_dim if actor.kind == "soft" else actor.act_dim

    class PbacActorModule(nn.Module):
        def __init__(self):
            super().__init__()
            self.members = nn.ModuleList(mlp(layers) for layers in actor.members)

        def forward(self, obs):
            heads = []
            for net in self.members:
                out = net(obs)
                out = out.reshape(*out.shape[:-1], actor.num_heads, per_head)
                a = torch.tanh(out[..., :actor.act_dim])
                if actor.kind == "det":
                    a = a.clamp(-actor.clamp, actor.clamp)
                heads.append(a)
            return torch.cat(heads, dim=-2).mean(dim=-2)

    return PbacActorModule().eval()


# ---------------------------------------------------------------------------------------------
# Observations CSV (the rules of `pbac eval --observations`, apps/pbac/eval_actions.h)

_DECIMAL_FLOAT = re.compile(r"[+-]?([0-9]+(\.[0-9]*)?|\.[0-9]+)([eE][+-]?[0-9]+)?")
_NON_FINITE_NAME = re.compile(r"[+-]?(nan|inf|infinity)", re.IGNORECASE)


def read_observations_csv(path, obs_dim):
    """float32 [rows, obs_dim] from a CSV file; raises ObservationError (exit 2 for a bad row or
    no rows, exit 3 for a file that cannot be read)."""
    try:
        with open(path, "rb") as f:
            text = f.read().decode("utf-8", errors="replace")
    except OSError as e:
        raise ObservationError(f"{path}: cannot read observations: {e.strerror}", 3) from None
    rows = []
    for number, line in enumerate(text.split("\n"), start=1):
        if line.endswith("\r"):
            line = line[:-1]
        if not line.strip(" \t"):
            continue
        fields = line.split(",")
        if len(fields) != obs_dim:
            raise ObservationError(
                f"{path}: row {number} has {len(fields)} value{'' if len(fields) == 1 else 's'}, "
                f"expected obs_dim = {obs_dim} comma-separated numbers")
        row = []
        for field, value in enumerate(fields, start=1):
            token = value.strip(" \t")
            problem = None
            if _NON_FINITE_NAME.fullmatch(token):
                problem = "is not finite"
            elif not _DECIMAL_FLOAT.fullmatch(token):
                problem = "is not a number"
            else:
                with np.errstate(over="ignore"):
                    x = np.float32(float(token))
                if not np.isfinite(x):
                    problem = "is out of the float range"
            if problem:
                raise ObservationError(
                    f"{path}: row {number}: value {field} '{token}' {problem} (expected "
                    f"{obs_dim} finite comma-separated numbers per row)")
            row.append(x)
        rows.append(row)
    if not rows:
        raise ObservationError(f"{path}: no observation rows (expected lines of {obs_dim} "
                               "comma-separated numbers)")
    return np.array(rows, dtype=np.float32)


def format_actions(actions):
    """CSV text of a float32 [B, act_dim] array, "{:.9g}" per value, one line per row."""
    return "".join(",".join(format(float(v), ".9g") for v in row) + "\n" for row in actions)


def main(argv=None):
    parser = argparse.ArgumentParser(
        prog="pbac_actor.py",
        description="Print pbac eval's actions for the observations of a CSV file, from a pbac "
                    "safetensors file (final_model.safetensors or a pbac export).")
    parser.add_argument("model", help="pbac safetensors file")
    parser.add_argument("observations", help="CSV file: obs_dim numbers a row, no header")
    parser.add_argument("--torch", action="store_true",
                        help="compute with the torch.nn.Module (to_torch) instead of numpy")
    args = parser.parse_args(argv)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            actor = load(args.model)
        for w in caught:
            print(f"pbac_actor: warning: {w.message}", file=sys.stderr)
        if actor.unsupported_reason:
            raise UnsupportedEvalAction(actor.unsupported_reason)
        obs = read_observations_csv(args.observations, actor.obs_dim)
        if args.torch:
            try:
                import torch
            except ImportError:
                print("pbac_actor: --torch: PyTorch is not importable", file=sys.stderr)
                return 2
            with torch.no_grad():
                actions = to_torch(actor)(torch.from_numpy(obs)).numpy().astype(np.float32)
        else:
            actions = actor.act(obs)
    except (ModelError, ObservationError) as e:
        print(f"pbac_actor: {' '.join(str(e).split())}", file=sys.stderr)
        return e.exit_code
    sys.stdout.write(format_actions(actions))
    sys.stdout.flush()
    return 0


if __name__ == "__main__":
    sys.exit(main())
