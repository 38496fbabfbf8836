#!/usr/bin/python3
"""Golden vectors for topoplan: an independent PyTorch reference of the three networks.

The networks are written here from the paper's equations and the comment blocks of
include/topoplan/models/{planner_gnn,link_classifier,policy}.h; nothing of the C++ project is
imported, and the .tpw files are written from the byte layout documented in
include/topoplan/core/tpw.h (so they also check the C++ reader).

Everything is computed in float64 from float32 weights and inputs (the stored references are the
float64 results rounded to float32), so a C++ float32 run is compared with the exact answer.

Usage:  /usr/bin/python3 tools/golden/make_golden.py --out tests/data/golden
        (see docs/golden-vectors.md for what each file holds)
"""

import argparse
import math
import os
import struct
import sys
import zlib

import numpy as np
import torch
import torch.nn as nn
import torch.nn.functional as Fn

torch.set_default_dtype(torch.float64)
torch.set_num_threads(1)
CHECK_F32 = False

# ---------------------------------------------------------------------------------------------
# .tpw writer (layout of include/topoplan/core/tpw.h, version 1.0)
# ---------------------------------------------------------------------------------------------

KIND_PLANNER, KIND_LINK, KIND_POLICY = 1, 2, 3
DT_F32, DT_I8, DT_I16, DT_I32 = 1, 2, 3, 4
ALIGN = 64


def _align(x):
    return (x + ALIGN - 1) // ALIGN * ALIGN


def _cstr(text, size):
    raw = text.encode("ascii")
    assert 0 < len(raw) < size, text
    return raw + b"\0" * (size - len(raw))


def write_tpw(path, kind, hparams, tensors):
    """hparams: [(key, int)]; tensors: [dict(name, dtype, shape, data: bytes, quant=None |
    (axis, scale f32[C], zero_point i32[C]))]. Returns the file's CRC32."""
    table_end = 64 + 32 * len(hparams) + 128 * len(tensors)
    data_offset = _align(table_end)
    cursor = data_offset
    placed = []
    for t in tensors:
        off = cursor
        cursor = off + len(t["data"])
        qoff = 0
        if t.get("quant") is not None:
            qoff = _align(cursor)
            axis, scale, zp = t["quant"]
            cursor = qoff + 8 * len(scale)
        placed.append((off, qoff))
        cursor = _align(cursor)
    # the file ends right after its last block (no tail padding)
    last = tensors[-1]
    end_last = placed[-1][1] + 8 * len(last["quant"][1]) if last.get("quant") is not None else \
        placed[-1][0] + len(last["data"])
    file_bytes = end_last
    buf = bytearray(file_bytes)
    struct.pack_into("<4sHHIIIIQQII16s", buf, 0, b"TPWF", 1, 0, 64, kind, len(hparams),
                     len(tensors), file_bytes, data_offset, 0, 0, b"\0" * 16)
    pos = 64
    for key, value in hparams:
        struct.pack_into("<24sq", buf, pos, _cstr(key, 24), int(value))
        pos += 32
    for t, (off, qoff) in zip(tensors, placed):
        shape = list(t["shape"]) + [0] * (4 - len(t["shape"]))
        qaxis, qkind = 0, 0
        if t.get("quant") is not None:
            qaxis, qkind = t["quant"][0], 1
        struct.pack_into("<64sII4IQQQIIQ", buf, pos, _cstr(t["name"], 64), t["dtype"],
                         len(t["shape"]), *shape, off, len(t["data"]), qoff, qaxis, qkind, 0)
        pos += 128
        buf[off:off + len(t["data"])] = t["data"]
        if t.get("quant") is not None:
            _, scale, zp = t["quant"]
            qb = np.asarray(scale, "<f4").tobytes() + np.asarray(zp, "<i4").tobytes()
            buf[qoff:qoff + len(qb)] = qb
    crc = zlib.crc32(bytes(buf)) & 0xFFFFFFFF
    struct.pack_into("<I", buf, 40, crc)
    with open(path, "wb") as f:
        f.write(buf)
    return crc


# ---------------------------------------------------------------------------------------------
# golden vector container (.tpgv): see docs/golden-vectors.md
#   "TPGV" u32 version=1 u32 count u32 reserved=0, then count records:
#   u32 name_len, name (ASCII, no NUL), u32 dtype (1 f32, 4 i32, 5 f64), u32 ndim (0..4),
#   u32 shape[ndim], data (product(shape) elements, little-endian, row-major)
# ---------------------------------------------------------------------------------------------

GV_F32, GV_I32, GV_F64 = 1, 4, 5


def write_tpgv(path, records):
    out = bytearray(b"TPGV" + struct.pack("<III", 1, len(records), 0))
    for name, arr in records:
        arr = np.asarray(arr)
        if arr.dtype == np.float32:
            code, le = GV_F32, "<f4"
        elif arr.dtype == np.float64:
            code, le = GV_F64, "<f8"
        elif arr.dtype in (np.int32, np.int64):
            code, le = GV_I32, "<i4"
        else:
            raise TypeError(f"{name}: {arr.dtype}")
        assert arr.ndim <= 4
        raw = name.encode("ascii")
        out += struct.pack("<I", len(raw)) + raw
        out += struct.pack("<II", code, arr.ndim) + struct.pack(f"<{arr.ndim}I", *arr.shape)
        out += np.ascontiguousarray(arr).astype(le).tobytes()
    with open(path, "wb") as f:
        f.write(out)


# ---------------------------------------------------------------------------------------------
# weights: random, float32-exact, stored either as f32 tensors or as i8 per-channel tensors
# whose dequantisation scale * (q - zero_point) is exact in float32 (compact storage of the
# large paper-size cases; the C++ test dequantises them and builds the f32 file in memory)
# ---------------------------------------------------------------------------------------------


def random_params(rng, shapes, gains, compact):
    """shapes: [(name, shape)]. A weight gets U(-g/sqrt(fan_in), g/sqrt(fan_in)), a bias
    U(-0.2, 0.2) (times its gain). Returns {name: (f32 array, quant or None)}."""
    out = {}
    for name, shape in shapes:
        gain = gains.get(name, 1.0)
        if len(shape) == 1:
            bound = 0.2 * gain
        else:
            bound = gain / math.sqrt(int(np.prod(shape[1:])))
        if not compact:
            w = rng.uniform(-bound, bound, size=shape).astype(np.float32)
            out[name] = (w, None)
            continue
        # per output channel c: scale_c a power of two (half of it on every third channel),
        # zero point in [-3, 3], q in [-127, 127]
        e = math.floor(math.log2(bound / 127.0))
        channels = shape[0]
        scale = np.array([2.0 ** e * (0.5 if c % 3 == 2 else 1.0) for c in range(channels)],
                         np.float32)
        zp = rng.integers(-3, 4, size=channels).astype(np.int32)
        q = rng.integers(-127, 128, size=shape).astype(np.int8)
        bshape = (channels,) + (1,) * (len(shape) - 1)
        w = (scale.reshape(bshape) * (q.astype(np.float32) - zp.reshape(bshape).astype(np.float32)))
        out[name] = (w.astype(np.float32), (q, scale, zp))
    return out


def tpw_tensors(params, order):
    tensors = []
    for name in order:
        w, quant = params[name]
        if quant is None:
            tensors.append(dict(name=name, dtype=DT_F32, shape=w.shape,
                                data=np.ascontiguousarray(w, "<f4").tobytes()))
        else:
            q, scale, zp = quant
            tensors.append(dict(name=name, dtype=DT_I8, shape=w.shape,
                                data=np.ascontiguousarray(q).tobytes(), quant=(0, scale, zp)))
    return tensors


def load_into(module, params):  # noqa: E302
    """Copies the f32 weights (as float64) into a torch module; names must match exactly."""
    sd = module.state_dict()
    assert set(sd.keys()) == set(params.keys()), (sorted(sd.keys()), sorted(params.keys()))
    with torch.no_grad():
        for name, p in module.named_parameters():
            w = torch.from_numpy(params[name][0].astype(np.float64))
            assert tuple(p.shape) == tuple(w.shape), (name, p.shape, w.shape)
            p.copy_(w)


def f32(t):
    return t.detach().numpy().astype(np.float32)


def grad_records(module, full_limit):
    """Gradient of every parameter: the full tensor when it has <= full_limit entries, else a
    summary: L2 norm and sum (f64) and 512 entries at seeded random flat indices."""
    recs = []
    g_rng = np.random.default_rng(4242)
    for name, p in module.named_parameters():
        g = p.grad.detach().numpy()
        if g.size <= full_limit:
            recs.append((f"grad/{name}", g.astype(np.float32)))
        else:
            flat = g.reshape(-1)
            idx = np.sort(g_rng.choice(flat.size, size=512, replace=False)).astype(np.int32)
            recs.append((f"gradsum/{name}/norm", np.array([np.sqrt((flat ** 2).sum())])))
            recs.append((f"gradsum/{name}/sum", np.array([flat.sum()])))
            recs.append((f"gradsum/{name}/index", idx))
            recs.append((f"gradsum/{name}/value", flat[idx].astype(np.float32)))
    return recs


# ---------------------------------------------------------------------------------------------
# planner GNN (paper section 3.1, eq. 1-5; planner_gnn.h)
# ---------------------------------------------------------------------------------------------


class PlannerRef(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.c = c
        N, K = c["N"], c["K"]
        self.input_dim = (K if c["use_visual"] else 0) + (N if c["input_probs"] else 0) + \
            (N if c["input_adj"] else 0) + 1 + N + N
        F = self.input_dim + c["R"]
        self.F = F
        self.msg_w1 = nn.Linear(2 * F, c["M"])
        self.msg_w2 = nn.Linear(2 * F, c["M"])
        self.agg = c.get("aggregation", 0)  # 0 GRU (the paper), 1 sum, 2 mean (the ablation)
        if self.agg == 0:
            self.gru = nn.GRU(c["M"], c["H"], c["gru_layers"])  # seq = neighbours j, batch = nodes i
        else:
            assert c["H"] == c["M"]
        self.mlp = nn.Sequential(nn.Linear(c["H"], c["R"]), nn.ReLU(), nn.Linear(c["R"], c["R"]))
        self.head = nn.Linear(c["R"], N)

    def tensor_order(self):
        names = ["msg_w1.weight", "msg_w1.bias", "msg_w2.weight", "msg_w2.bias"]
        for l in range(self.c["gru_layers"] if self.agg == 0 else 0):
            names += [f"gru.weight_ih_l{l}", f"gru.weight_hh_l{l}", f"gru.bias_ih_l{l}",
                      f"gru.bias_hh_l{l}"]
        names += ["mlp.0.weight", "mlp.0.bias", "mlp.2.weight", "mlp.2.bias", "head.weight",
                  "head.bias"]
        return names

    def shapes(self):
        sd = self.state_dict()
        return [(n, tuple(sd[n].shape)) for n in self.tensor_order()]

    def forward(self, g):
        """g: dict with n, target, features [n,K], probs [n,n], adj [n,n] or None, dist [n,n].
        The graph is embedded in full N-sized tensors; padding is handled by masks only."""
        c = self.c
        N, n = c["N"], g["n"]
        valid = torch.arange(N) < n  # node mask
        pair_valid = valid[:, None] & valid[None, :]

        def padded(a):  # n x n (numpy) -> N x N, zeros outside the valid block
            out = torch.zeros(N, N)
            out[:n, :n] = torch.from_numpy(np.asarray(a, np.float64))
            return out

        parts = []
        if c["use_visual"]:
            v = torch.zeros(N, c["K"])
            v[:n] = torch.from_numpy(g["features"].astype(np.float64))
            parts.append(v)
        if c["input_probs"]:
            parts.append(padded(g["probs"]))
        if c["input_adj"]:
            parts.append(padded(g["adj"]) if g.get("adj") is not None else torch.zeros(N, N))
        t = torch.zeros(N, 1)
        t[g["target"], 0] = 1.0
        dist = padded(g["dist"])
        dmax = dist.masked_fill(~pair_valid, -math.inf).max()
        d = dist / dmax
        s = torch.eye(N)
        x = torch.cat(parts + [t, d, s], dim=1)  # x_i
        x = x * valid[:, None]  # padding rows carry nothing
        r = torch.zeros(N, c["R"])  # r^(0) = 0
        h = torch.zeros(c["gru_layers"], N, c["H"])
        rs = []
        for _ in range(c["steps"]):
            if not c["carry_hidden"]:
                h = torch.zeros_like(h)
            nv = torch.cat([x, r], dim=1)  # n_i = [x_i, r_i]
            F = nv.shape[1]
            pair = torch.cat([nv[:, None, :].expand(N, N, F), nv[None, :, :].expand(N, N, F)], 2)
            m = self.msg_w1(pair) * torch.sigmoid(self.msg_w2(pair))  # eq. (1), m[i, j]
            if self.agg != 0:  # sum / mean over the valid neighbours instead of the GRU
                hs = (m * valid[None, :, None]).sum(1)
                if self.agg == 2:
                    hs = hs / n
                r = torch.relu(self.mlp(hs)) * valid[:, None]
                rs.append(r[:n])
                continue
            for j in range(N):  # eq. (2)-(3): neighbours in index order
                _, h_new = self.gru(m[:, j, :].unsqueeze(0), h)
                # padding neighbours never reach the GRU (the state stays as it is)
                h = torch.where(valid[j], h_new, h)
            r = torch.relu(self.mlp(h[-1]))  # r' = MLP(h^N), ReLU after both layers
            r = r * valid[:, None]
            rs.append(r[:n])
        logits = self.head(r)  # eq. (5)
        logits_m = logits.masked_fill(~valid[None, :], -math.inf)
        probs = torch.softmax(logits_m, dim=1)
        return x[:n], torch.stack(rs), logits[:n, :n], probs[:n, :n]


def planner_hparams(c):
    return [("N", c["N"]), ("K", c["K"]), ("M", c["M"]), ("H", c["H"]),
            ("gru_layers", c["gru_layers"]), ("R", c["R"]), ("steps", c["steps"]),
            ("use_visual", int(c["use_visual"])), ("input_probs", int(c["input_probs"])),
            ("input_adj", int(c["input_adj"])), ("carry_hidden", int(c["carry_hidden"])),
            ("aggregation", c.get("aggregation", 0))]


def random_graph(rng, c, n):
    pos = rng.uniform(0.0, 10.0, size=(n, 2))
    dist = np.sqrt(((pos[:, None, :] - pos[None, :, :]) ** 2).sum(-1)).astype(np.float32)
    probs = rng.uniform(0.0, 1.0, size=(n, n))
    probs = ((probs + probs.T) / 2).astype(np.float32)
    np.fill_diagonal(probs, 1.0)
    adj = (rng.uniform(size=(n, n)) < 0.3)
    adj = (adj | adj.T).astype(np.float32)
    np.fill_diagonal(adj, 1.0)
    g = dict(n=n, target=int(rng.integers(0, n)), dist=dist, probs=probs,
             positions=pos.astype(np.float32))
    if c["use_visual"]:
        g["features"] = rng.uniform(0.0, 1.0, size=(n, c["K"])).astype(np.float32)
    if c["input_adj"]:
        g["adj"] = adj
    g["labels"] = rng.integers(0, n, size=n).astype(np.int32)
    g["node_weights"] = rng.uniform(0.25, 2.0, size=n).astype(np.float32)
    return g


def planner_case(out_dir, name, c, n, seed, compact, weights_from=None, grad=True,
                 full_grad_limit=1 << 30, gains=None, debug=True):
    rng = np.random.default_rng(seed)
    model = PlannerRef(c)
    if weights_from is None:
        params = random_params(rng, model.shapes(), gains or {}, compact)
        crc = write_tpw(os.path.join(out_dir, f"{name}.tpw"), KIND_PLANNER, planner_hparams(c),
                        tpw_tensors(params, model.tensor_order()))
    else:
        params, crc = weights_from
    load_into(model, params)
    g = random_graph(rng, c, n)
    x, rs, logits, probs = model(g)
    if CHECK_F32:  # how far a float32 evaluation of the same network lands from float64
        torch.set_default_dtype(torch.float32)
        m32 = PlannerRef(c).float()
        load_into(m32, params)
        with torch.no_grad():
            l32 = m32(g)[2].double()
        torch.set_default_dtype(torch.float64)
        print(f"  {name}: float32 torch vs float64 reference: max |logit diff| "
              f"{(l32 - logits).abs().max().item():.2e}")
    # weighted cross-entropy L = -sum_i w_i log A_i[y_i] over the valid nodes
    logp = torch.log(probs)
    w = torch.from_numpy(g["node_weights"].astype(np.float64))
    y = torch.from_numpy(g["labels"].astype(np.int64))
    loss = -(w * logp[torch.arange(n), y]).sum()
    recs = [("tpw_crc32", np.array([np.int64(crc)]).astype(np.uint32).view(np.int32)),
            ("num_nodes", np.array([n], np.int32)), ("target", np.array([g["target"]], np.int32)),
            ("positions", g["positions"]), ("distances", g["dist"])]
    if c["use_visual"]:
        recs.append(("features", g["features"]))
    if c["input_probs"]:
        recs.append(("probabilities", g["probs"]))
    if c["input_adj"]:
        recs.append(("adjacency", g["adj"]))
    recs += [("logits", f32(logits)), ("probs", f32(probs))]
    if debug:  # intermediate values, to locate a mismatch (left out of the paper case for size)
        recs += [("debug/x", f32(x)), ("debug/r", f32(rs))]
    recs += [("labels", g["labels"]), ("node_weights", g["node_weights"]),
             ("loss", np.array([loss.item()], np.float64))]
    if grad:
        model.zero_grad()
        loss.backward()
        recs += grad_records(model, full_grad_limit)
    write_tpgv(os.path.join(out_dir, f"{name}.tpgv"), recs)
    pm = probs.detach().numpy()
    print(f"{name}: n={n} logits std {logits.std().item():.3f} range "
          f"[{logits.min().item():.2f}, {logits.max().item():.2f}] mean max-prob "
          f"{pm.max(1).mean():.3f} (uniform {1.0 / n:.3f}) loss {loss.item():.4f}")
    return params, crc


# ---------------------------------------------------------------------------------------------
# observation encoder (link classifier) and policy CNN: AtariNet conv stack
# ---------------------------------------------------------------------------------------------


def conv_out(s):
    s = (s - 8) // 4 + 1
    s = (s - 4) // 2 + 1
    return s - 3 + 1


class ConvStack(nn.Module):
    def __init__(self, channels, image, fc):
        super().__init__()
        self.conv1 = nn.Conv2d(channels, 32, 8, stride=4)
        self.conv2 = nn.Conv2d(32, 64, 4, stride=2)
        self.conv3 = nn.Conv2d(64, 64, 3, stride=1)
        self.fc = nn.Linear(64 * conv_out(image) ** 2, fc)

    def forward(self, obs):  # obs [C, S, S] -> [fc]
        y = torch.relu(self.conv1(obs[None]))
        y = torch.relu(self.conv2(y))
        y = torch.relu(self.conv3(y))
        return torch.relu(self.fc(y.reshape(1, -1)))[0]  # flatten in (C, H, W) order


CONV_NAMES = ["conv1.weight", "conv1.bias", "conv2.weight", "conv2.bias", "conv3.weight",
              "conv3.bias", "fc.weight", "fc.bias"]


class LinkRef(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.c = c
        self.encoder = ConvStack(c["channels"], c["image"], c["K"])
        self.link = nn.Sequential(nn.Linear(2 * c["K"] + 4, c["link_hidden"]), nn.ReLU(),
                                  nn.Linear(c["link_hidden"], 1))

    def tensor_order(self):
        return ["encoder." + n for n in CONV_NAMES] + ["link.0.weight", "link.0.bias",
                                                       "link.2.weight", "link.2.bias"]

    def link_logit(self, fi, fj, pose):
        return self.link(torch.cat([fi, fj, pose]))[0]


def relative_pose(pi, pj):
    """Node j seen from node i: position in i's frame (x along i's heading) and the heading
    difference, [dx, dy, cos(dθ), sin(dθ)]."""
    dx, dy = pj[0] - pi[0], pj[1] - pi[1]
    c, s = math.cos(pi[2]), math.sin(pi[2])
    dth = pj[2] - pi[2]
    return np.array([c * dx + s * dy, -s * dx + c * dy, math.cos(dth), math.sin(dth)])


def random_obs(rng, channels, image):
    obs = rng.uniform(0.0, 1.0, size=(channels, image, image))
    if channels >= 4:
        obs[3] = rng.uniform(0.0, 5.0, size=(image, image))  # depth in metres
    return obs.astype(np.float32)


def link_hparams(c):
    return [("channels", c["channels"]), ("image", c["image"]), ("K", c["K"]),
            ("link_hidden", c["link_hidden"])]


def random_model_file(rng, model, out_dir, name, kind, hparams, gains, compact):
    """Random parameters for every tensor of `model` in its file order, written as OUT/NAME.tpw
    and loaded into the model; returns (params, the file's CRC)."""
    sd = model.state_dict()
    order = model.tensor_order()
    params = random_params(rng, [(n, tuple(sd[n].shape)) for n in order], gains or {}, compact)
    crc = write_tpw(os.path.join(out_dir, f"{name}.tpw"), kind, hparams, tpw_tensors(params, order))
    load_into(model, params)
    return params, crc


def link_case(out_dir, name, c, seed, compact, gains=None):
    rng = np.random.default_rng(seed)
    model = LinkRef(c)
    params, crc = random_model_file(rng, model, out_dir, name, KIND_LINK, link_hparams(c), gains, compact)
    obs = np.stack([random_obs(rng, c["channels"], c["image"]) for _ in range(2)])
    poses = np.array([[rng.uniform(0, 10), rng.uniform(0, 10), rng.uniform(-math.pi, math.pi)]
                      for _ in range(2)], np.float32)
    with torch.no_grad():
        feats = torch.stack([model.encoder(torch.from_numpy(o.astype(np.float64))) for o in obs])
        # pairs (0, 1) and (1, 0); the pose fed to f_link is the float32 one that is stored
        pose01 = relative_pose(poses[0].astype(np.float64), poses[1].astype(np.float64))
        pose10 = relative_pose(poses[1].astype(np.float64), poses[0].astype(np.float64))
        pose_ij = np.stack([pose01, pose10]).astype(np.float32)
        f32feats = feats.numpy().astype(np.float32).astype(np.float64)
        logits = []
        for p, (i, j) in enumerate([(0, 1), (1, 0)]):
            logits.append(model.link_logit(torch.from_numpy(f32feats[i]),
                                           torch.from_numpy(f32feats[j]),
                                           torch.from_numpy(pose_ij[p].astype(np.float64))))
        logits = torch.stack(logits)
    prob = torch.sigmoid(logits)
    recs = [("tpw_crc32", np.array([np.int64(crc)]).astype(np.uint32).view(np.int32)),
            ("obs", obs), ("poses", poses), ("pair_index", np.array([[0, 1], [1, 0]], np.int32)),
            ("pose_ij", pose_ij), ("features", f32(feats)), ("link_logit", f32(logits)),
            ("link_prob", f32(prob))]
    write_tpgv(os.path.join(out_dir, f"{name}.tpgv"), recs)
    fe = feats.numpy()
    print(f"{name}: features mean {fe.mean():.3f} nonzero {np.mean(fe > 0):.2f} "
          f"link logits {logits.numpy()} prob {prob.numpy()}")


# ---------------------------------------------------------------------------------------------
# policy (policy.h): conv stack -> z; h' = GRU([z, goal], h); actor(h'), critic(h')
# ---------------------------------------------------------------------------------------------


class PolicyRef(nn.Module):
    def __init__(self, c):
        super().__init__()
        self.c = c
        stack = ConvStack(c["channels"], c["image"], c["fc"])
        self.conv1, self.conv2, self.conv3, self.fc = stack.conv1, stack.conv2, stack.conv3, stack.fc
        self.gru = nn.GRU(c["fc"] + c["goal_dim"], c["hidden"], 1)
        self.actor = nn.Linear(c["hidden"], 4)
        self.critic = nn.Linear(c["hidden"], 1)

    def tensor_order(self):
        return CONV_NAMES + ["gru.weight_ih_l0", "gru.weight_hh_l0", "gru.bias_ih_l0",
                             "gru.bias_hh_l0", "actor.weight", "actor.bias", "critic.weight",
                             "critic.bias"]

    def step(self, obs, goal, h):
        y = torch.relu(self.conv1(obs[None]))
        y = torch.relu(self.conv2(y))
        y = torch.relu(self.conv3(y))
        z = torch.relu(self.fc(y.reshape(1, -1)))[0]
        inp = torch.cat([z, goal]) if self.c["goal_dim"] > 0 else z
        _, h_new = self.gru(inp[None, None, :], h[None, None, :])
        h_new = h_new[0, 0]
        return self.actor(h_new), self.critic(h_new)[0], h_new


def policy_hparams(c):
    return [("channels", c["channels"]), ("image", c["image"]), ("fc", c["fc"]),
            ("hidden", c["hidden"]), ("goal_dim", c["goal_dim"])]


def policy_case(out_dir, name, c, seed, compact, grad=True, full_grad_limit=1 << 30, gains=None):
    rng = np.random.default_rng(seed)
    model = PolicyRef(c)
    params, crc = random_model_file(rng, model, out_dir, name, KIND_POLICY, policy_hparams(c), gains, compact)
    T = 2
    obs = np.stack([random_obs(rng, c["channels"], c["image"]) for _ in range(T)])
    goal = np.zeros((T, c["goal_dim"]), np.float32)
    for t in range(T):
        if c["goal_dim"] >= 3:
            a = rng.uniform(-math.pi, math.pi)
            goal[t, :3] = [rng.uniform(0.5, 5.0), math.cos(a), math.sin(a)]
    cvec = np.array([0.7, -1.3, 0.4, 1.1], np.float32)  # loss weights of the logits
    h = torch.zeros(c["hidden"])  # the recurrence starts from h = 0
    logits, values, hiddens = [], [], []
    for t in range(T):
        lg, v, h = model.step(torch.from_numpy(obs[t].astype(np.float64)),
                              torch.from_numpy(goal[t].astype(np.float64)), h)
        logits.append(lg)
        values.append(v)
        hiddens.append(h)
    logits, values, hiddens = torch.stack(logits), torch.stack(values), torch.stack(hiddens)
    # L = sum_t (c . logits_t + value_t), through both steps (the recurrence included)
    loss = (logits * torch.from_numpy(cvec.astype(np.float64))).sum() + values.sum()
    recs = [("tpw_crc32", np.array([np.int64(crc)]).astype(np.uint32).view(np.int32)),
            ("obs", obs)] + ([("goal", goal)] if c["goal_dim"] > 0 else []) + [
            ("logits", f32(logits)), ("value", f32(values)),
            ("hidden", f32(hiddens)), ("loss_c", cvec), ("loss", np.array([loss.item()]))]
    if grad:
        model.zero_grad()
        loss.backward()
        recs += grad_records(model, full_grad_limit)
    write_tpgv(os.path.join(out_dir, f"{name}.tpgv"), recs)
    pr = torch.softmax(logits, 1).detach().numpy()
    print(f"{name}: logits {logits.detach().numpy().round(3).tolist()} probs max "
          f"{pr.max(1).round(3).tolist()} value {values.detach().numpy().round(3).tolist()} "
          f"|h| {hiddens.norm(dim=1).detach().numpy().round(3).tolist()}")


# ---------------------------------------------------------------------------------------------
# PPO (src/train/ppo_*.h): GAE, advantage normalisation and the clipped loss of one minibatch
# of whole trajectories through the recurrent policy, on a tiny rollout
# ---------------------------------------------------------------------------------------------


def ppo_case(out_dir, name, c, seed, T=4, E=2, gamma=0.99, lam=0.95, clip=0.1, value_coef=0.5,
             entropy_coef=0.001):
    """A rollout of E envs x T steps, step-major [T, E]: env 1 starts an episode at t = 0 and
    again at t = 2 (its episode ends with step 1), env 0 runs on from a random state. The loss
    is the minibatch of both trajectories; old log-probabilities are the model's own plus
    noise, so that ratios leave the clip range on both sides."""
    rng = np.random.default_rng(seed)
    model = PolicyRef(c)
    params, crc = random_model_file(rng, model, out_dir, name, KIND_POLICY, policy_hparams(c),
                                    POLICY_GAINS, compact=False)
    H = c["hidden"]
    obs = np.stack([[random_obs(rng, c["channels"], c["image"]) for _ in range(E)]
                    for _ in range(T)])
    goal = np.zeros((T, E, 3), np.float32)
    for t in range(T):
        for e in range(E):
            a = rng.uniform(-math.pi, math.pi)
            goal[t, e] = [rng.uniform(0.2, 5.0), math.cos(a), math.sin(a)]
    done = np.zeros((T, E), np.int32)
    done[1, 1] = 1
    starts = np.zeros((T, E), np.int32)
    starts[0, 1] = 1
    starts[2, 1] = 1
    h0 = np.zeros((E, H), np.float32)
    h0[0] = rng.uniform(-0.5, 0.5, size=H).astype(np.float32)
    actions = rng.integers(0, 4, size=(T, E)).astype(np.int32)
    rewards = rng.uniform(-0.3, 0.3, size=(T, E)).astype(np.float32)
    rewards[1, 1] = 10.0
    values = rng.uniform(-1.0, 1.0, size=(T, E)).astype(np.float32)
    last_values = rng.uniform(-1.0, 1.0, size=E).astype(np.float32)
    # GAE(gamma, lambda) and the returns, then the normalised advantages (unbiased std)
    adv = np.zeros((T, E))
    for e in range(E):
        gae = 0.0
        for t in reversed(range(T)):
            nv = last_values[e] if t == T - 1 else values[t + 1, e]
            nt = 1.0 - done[t, e]
            delta = float(rewards[t, e]) + gamma * float(nv) * nt - float(values[t, e])
            gae = delta + gamma * lam * nt * gae
            adv[t, e] = gae
    returns = adv + values.astype(np.float64)
    a = torch.from_numpy(adv.reshape(-1))
    adv_norm = ((a - a.mean()) / (a.std() + 1e-5)).numpy().reshape(T, E)
    # the policy over each trajectory, the recurrent state zeroed where an episode starts
    logits = [[None] * E for _ in range(T)]
    vpred = [[None] * E for _ in range(T)]
    for e in range(E):
        h = torch.from_numpy(h0[e].astype(np.float64))
        for t in range(T):
            if starts[t, e] and t > 0:
                h = torch.zeros(H)
            lg, v, h = model.step(torch.from_numpy(obs[t, e].astype(np.float64)),
                                  torch.from_numpy(goal[t, e].astype(np.float64)), h)
            logits[t][e], vpred[t][e] = lg, v
    L = torch.stack([torch.stack(r) for r in logits])  # [T, E, 4]
    V = torch.stack([torch.stack(r) for r in vpred])   # [T, E]
    logp_all = torch.log_softmax(L, -1)
    act = torch.from_numpy(actions.astype(np.int64))
    logp = logp_all.gather(-1, act[..., None])[..., 0]
    old_logp = (logp.detach().numpy() + rng.normal(0.0, 0.15, size=(T, E))).astype(np.float32)
    ratio = torch.exp(logp - torch.from_numpy(old_logp.astype(np.float64)))
    A = torch.from_numpy(adv_norm.astype(np.float32).astype(np.float64))
    surrogate = -torch.min(ratio * A, torch.clamp(ratio, 1 - clip, 1 + clip) * A).mean()
    R = torch.from_numpy(returns.astype(np.float32).astype(np.float64))
    value_loss = 0.5 * ((V - R) ** 2).mean()
    entropy = -(torch.softmax(L, -1) * logp_all).sum(-1).mean()
    loss = surrogate + value_coef * value_loss - entropy_coef * entropy
    model.zero_grad()
    loss.backward()
    clipped = ((ratio - 1).abs() > clip).double().mean().item()
    recs = [("tpw_crc32", np.array([np.int64(crc)]).astype(np.uint32).view(np.int32)),
            ("obs", obs.reshape(T, E, -1)), ("goal", goal), ("h0", h0), ("starts", starts),
            ("done", done), ("actions", actions), ("rewards", rewards), ("values", values),
            ("last_values", last_values), ("old_logp", old_logp),
            ("advantages", adv.astype(np.float32)), ("advantages_norm", adv_norm.astype(np.float32)),
            ("returns", returns.astype(np.float32)), ("logits", f32(L)), ("value_pred", f32(V)),
            ("loss", np.array([loss.item()])), ("surrogate", np.array([surrogate.item()])),
            ("value_loss", np.array([value_loss.item()])), ("entropy", np.array([entropy.item()])),
            ("hparams", np.array([gamma, lam, clip, value_coef, entropy_coef]))]
    recs += grad_records(model, 4096)  # the conv weights as summaries: a small file
    write_tpgv(os.path.join(out_dir, f"{name}.tpgv"), recs)
    print(f"{name}: loss {loss.item():.6f} (surrogate {surrogate.item():.4f}, value "
          f"{value_loss.item():.4f}, entropy {entropy.item():.4f}), clipped {clipped:.2f}")


# ---------------------------------------------------------------------------------------------
# the cases
# ---------------------------------------------------------------------------------------------

PLANNER_PAPER = dict(N=32, K=512, M=256, H=256, gru_layers=2, R=256, steps=6, use_visual=True,
                     input_probs=True, input_adj=False, carry_hidden=True)
PLANNER_EMBEDDED = dict(PLANNER_PAPER, K=64, M=64, H=64, R=64)
# small variants with every width different, so that a swapped dimension cannot pass
PLANNER_SMALL = dict(N=12, K=16, M=24, H=20, gru_layers=2, R=18, steps=3, use_visual=True,
                     input_probs=True, input_adj=False, carry_hidden=True)
LINK_PAPER = dict(channels=4, image=64, K=512, link_hidden=256)
LINK_EMBEDDED = dict(channels=4, image=64, K=64, link_hidden=64)
POLICY_PAPER = dict(channels=4, image=64, fc=512, hidden=512, goal_dim=3)
POLICY_EMBEDDED = dict(channels=4, image=64, fc=256, hidden=256, goal_dim=3)  # PolicyConfig::embedded()
POLICY_EXPLORE = dict(channels=4, image=48, fc=40, hidden=24, goal_dim=0)
POLICY_TINY = dict(channels=4, image=36, fc=12, hidden=10, goal_dim=3)  # the PPO case

# gains: scaled so that logits are far from a uniform softmax
PLANNER_GAINS = {"head.weight": 12.0, "mlp.0.weight": 2.0, "mlp.2.weight": 2.0}
POLICY_GAINS = {"actor.weight": 10.0, "critic.weight": 4.0, "fc.weight": 2.0}
LINK_GAINS = {"link.2.weight": 10.0, "encoder.fc.weight": 2.0}


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--out", default="tests/data/golden")
    ap.add_argument("--only", default="", help="comma-separated case names (default: all)")
    ap.add_argument("--check-f32", action="store_true",
                    help="also run the planners in float32 and print the difference")
    args = ap.parse_args()
    global CHECK_F32
    CHECK_F32 = args.check_f32
    os.makedirs(args.out, exist_ok=True)
    only = set(filter(None, args.only.split(",")))

    def want(n):
        return not only or n in only

    G = PLANNER_GAINS
    if want("planner_paper"):
        planner_case(args.out, "planner_paper", PLANNER_PAPER, 32, 101, compact=True,
                     full_grad_limit=16384, gains=dict(G, **{"head.weight": 30.0}), debug=False)
    if want("planner_embedded") or want("planner_embedded_padded"):
        w = planner_case(args.out, "planner_embedded", PLANNER_EMBEDDED, 32, 102, compact=False,
                         gains=G)
        planner_case(args.out, "planner_embedded_padded", PLANNER_EMBEDDED, 20, 103,
                     compact=False, weights_from=w, gains=G)
    if want("planner_no_visual"):
        planner_case(args.out, "planner_no_visual", dict(PLANNER_SMALL, use_visual=False), 12,
                     104, compact=False, gains=G)
    if want("planner_no_carry"):
        planner_case(args.out, "planner_no_carry", dict(PLANNER_SMALL, carry_hidden=False), 12,
                     105, compact=False, gains=G)
    if want("planner_adjacency"):
        planner_case(args.out, "planner_adjacency",
                     dict(PLANNER_SMALL, input_probs=False, input_adj=True, gru_layers=3), 9,
                     106, compact=False, gains=G)
    if want("planner_sum"):
        planner_case(args.out, "planner_sum", dict(PLANNER_SMALL, M=20, aggregation=1), 10, 107,
                     compact=False, gains={"head.weight": 4.0})  # sums grow: smaller gains
    if want("planner_mean"):
        planner_case(args.out, "planner_mean", dict(PLANNER_SMALL, M=20, aggregation=2), 10, 108,
                     compact=False, gains=G)
    if want("link_paper"):
        link_case(args.out, "link_paper", LINK_PAPER, 201, compact=True, gains=LINK_GAINS)
    if want("link_embedded"):
        link_case(args.out, "link_embedded", LINK_EMBEDDED, 202, compact=False, gains=LINK_GAINS)
    if want("policy_paper"):
        policy_case(args.out, "policy_paper", POLICY_PAPER, 301, compact=True,
                    full_grad_limit=16384, gains=dict(POLICY_GAINS, **{"actor.weight": 40.0}))
    if want("policy_embedded"):
        policy_case(args.out, "policy_embedded", POLICY_EMBEDDED, 302, compact=True,
                    full_grad_limit=16384, gains=POLICY_GAINS)
    if want("policy_explore"):
        policy_case(args.out, "policy_explore", POLICY_EXPLORE, 303, compact=True,
                    gains=POLICY_GAINS)
    if want("ppo_tiny"):
        ppo_case(args.out, "ppo_tiny", POLICY_TINY, 401)
    return 0


if __name__ == "__main__":
    sys.exit(main())
