"""Helpers building hostile skcam model files (test_persistence, test_fuzz): no test here.

A model file is an outer zip (manifest.json, model.skops, signature.json) around the skops
zip (schema.json, *.npy). ``forge`` rewrites either level and recomputes every digest (and
the HMAC when given the key), so a test sees only the check it aims at. ``raw_zip`` writes a
zip by hand, so that entries can be duplicated, pre-compressed or lie about their sizes.
"""

import hashlib
import hmac
import io
import json
import struct
import zipfile
import zlib


def read_outer(path):
    with zipfile.ZipFile(path) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def read_inner(path):
    with zipfile.ZipFile(io.BytesIO(read_outer(path)["model.skops"])) as archive:
        return {name: archive.read(name) for name in archive.namelist()}


def zip_bytes(members, compression=zipfile.ZIP_DEFLATED):
    """A zip of ``members`` (a dict, or a list of (name, bytes) pairs allowing duplicates)."""
    buffer = io.BytesIO()
    items = members.items() if isinstance(members, dict) else members
    with zipfile.ZipFile(buffer, "w", compression=compression) as archive, \
            _quiet_duplicates():
        for name, data in items:
            archive.writestr(name, data)
    return buffer.getvalue()


class _quiet_duplicates:
    def __enter__(self):
        import warnings
        self._ctx = warnings.catch_warnings()
        self._ctx.__enter__()
        warnings.simplefilter("ignore", UserWarning)  # "Duplicate name"

    def __exit__(self, *exc):
        return self._ctx.__exit__(*exc)


def sign(manifest_bytes, key=None):
    return json.dumps({
        "manifest_sha256": hashlib.sha256(manifest_bytes).hexdigest(),
        "hmac_sha256": (None if key is None else
                        hmac.new(key.encode(), manifest_bytes, hashlib.sha256).hexdigest()),
    }).encode()


def forge(src, dst, *, inner=None, schema=None, manifest=None, outer=None, key=None):
    """Copy the model file ``src`` to ``dst`` with changes, every digest recomputed.

    ``inner``: function of the inner members dict (returns members, a dict or pair list) or
    raw bytes for model.skops; ``schema``: function editing the parsed schema.json in
    place; ``manifest``: function editing the parsed manifest in place; ``outer``: function
    of the final outer members dict returning a dict or pair list (no digest updates).
    """
    members = read_outer(src)
    blob = members["model.skops"]
    if inner is not None or schema is not None:
        entries = read_inner(src)
        if schema is not None:
            tree = json.loads(entries["schema.json"])
            schema(tree)
            entries["schema.json"] = json.dumps(tree).encode()
        if callable(inner):
            entries = inner(entries)
        blob = inner if isinstance(inner, bytes) else zip_bytes(entries)
    tree = json.loads(members["manifest.json"])
    tree["files"]["model.skops"] = hashlib.sha256(blob).hexdigest()
    if manifest is not None:
        manifest(tree)
    manifest_bytes = json.dumps(tree).encode()
    members = {"manifest.json": manifest_bytes, "model.skops": blob,
               "signature.json": sign(manifest_bytes, key)}
    if outer is not None:
        members = outer(members)
    with open(dst, "wb") as fh:
        fh.write(zip_bytes(members, compression=zipfile.ZIP_STORED))
    return dst


def find(tree, predicate):
    """Every dict inside a parsed JSON ``tree`` satisfying ``predicate``."""
    found, stack = [], [tree]
    while stack:
        node = stack.pop()
        if isinstance(node, dict):
            if predicate(node):
                found.append(node)
            stack.extend(node.values())
        elif isinstance(node, list):
            stack.extend(node)
    return found


def raw_zip(entries):
    """A zip written by hand; ``entries`` are dicts with name, data (the stored bytes),
    method (0 stored, 8 deflated), crc, size (the declared uncompressed size)."""
    out, central = io.BytesIO(), []
    for e in entries:
        name = e["name"].encode()
        offset = out.tell()
        out.write(struct.pack("<4sHHHHHIIIHH", b"PK\x03\x04", 20, 0, e["method"], 0, 0,
                              e["crc"], len(e["data"]), e["size"], len(name), 0))
        out.write(name + e["data"])
        central.append(struct.pack("<4sHHHHHHIIIHHHHHII", b"PK\x01\x02", 20, 20, 0,
                                   e["method"], 0, 0, e["crc"], len(e["data"]), e["size"],
                                   len(name), 0, 0, 0, 0, 0, offset) + name)
    start = out.tell()
    for c in central:
        out.write(c)
    out.write(struct.pack("<4sHHHHIIH", b"PK\x05\x06", 0, 0, len(entries), len(entries),
                          out.tell() - start, start, 0))
    return out.getvalue()


def zeros_bomb(n_mib):
    """A raw deflate stream of ``n_mib`` MiB of zeros (about 1 KiB per MiB), and its CRC."""
    comp = zlib.compressobj(9, zlib.DEFLATED, -15)
    chunk = bytes(2**20)
    block = comp.compress(chunk) + comp.flush(zlib.Z_FULL_FLUSH)  # identical for each MiB
    crc = 0
    big = bytes(64 * 2**20)
    for _ in range(n_mib // 64):
        crc = zlib.crc32(big, crc)
    for _ in range(n_mib % 64):
        crc = zlib.crc32(chunk, crc)
    return block * n_mib + comp.flush(), crc


# -- a child process that loads model files: a crash or hang there fails a test, not the run --
_WORKER = r"""
import json, sys, traceback
import numpy as np
sys.path.insert(0, sys.argv[1])
from skcam.persistence import load_model
for line in sys.stdin:
    path, data, method, out = json.loads(line)
    try:
        model = load_model(path)
    except ValueError as exc:
        reply = {"refused": str(exc)}
    except BaseException as exc:
        reply = {"error": f"load: {type(exc).__name__}: {exc}"}
    else:
        try:
            np.save(out, np.asarray(getattr(model, method)(np.load(data))), allow_pickle=False)
            reply = {"loaded": out}
        except ValueError as exc:
            reply = {"predict_refused": str(exc)}
        except BaseException as exc:
            reply = {"error": f"{method}: {type(exc).__name__}: {exc}"}
    print(json.dumps(reply), flush=True)
"""


class ChildLoader:
    """Loads model files in a child Python (restarted after a crash) with a timeout.

    ``ask(path, data, method)`` returns the child's reply: ``{"refused": message}`` for
    a ValueError at load, ``{"loaded": out}`` with ``method``'s output saved as ``out``
    (``.npy``), ``{"predict_refused": message}`` for a ValueError from ``method``,
    ``{"error": ...}`` for any other exception, ``{"crashed": exit status}`` when the
    child died (a segfault: -11) and ``{"hung": timeout}`` when it did not answer.
    """

    def __init__(self, root, timeout=60.0):
        self.root, self.timeout, self.proc = str(root), timeout, None

    def _start(self):
        import os
        import subprocess
        import sys

        env = dict(os.environ, OMP_NUM_THREADS="1", PYTHONWARNINGS="ignore")
        self.proc = subprocess.Popen([sys.executable, "-u", "-c", _WORKER, self.root],
                                     stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                     stderr=subprocess.DEVNULL, text=True, env=env)

    def ask(self, path, data, method):
        import select

        if self.proc is None or self.proc.poll() is not None:
            self._start()
        out = f"{path}.out.npy"
        try:
            self.proc.stdin.write(json.dumps([str(path), str(data), method, out]) + "\n")
            self.proc.stdin.flush()
        except BrokenPipeError:
            return {"crashed": self.proc.wait()}
        ready, _, _ = select.select([self.proc.stdout], [], [], self.timeout)
        if not ready:
            self.close()
            return {"hung": self.timeout}
        line = self.proc.stdout.readline()
        if not line:
            return {"crashed": self.proc.wait()}
        return json.loads(line)

    def close(self):
        if self.proc is not None:
            self.proc.kill()
            self.proc.wait()
            self.proc = None
