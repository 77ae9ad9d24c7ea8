#!/usr/bin/python3
"""Writes the seed corpus of fuzz_pickle into tests/fuzz/corpus/pickle/.

Needs Debian's python3-numpy (apt-get install python3-numpy) so the seeds are numpy's own bytes;
only needed to regenerate the committed corpus, never by the build or the tests. Seeds stay
small (a few KB) so libFuzzer mutates them quickly. Hostile seeds are written as raw bytes and
are never loaded here.
"""
import os
import pickle
import sys

import numpy as np

OUT = os.path.join(os.path.dirname(os.path.abspath(__file__)), "corpus", "pickle")


def write(name, data):
    with open(os.path.join(OUT, name), "wb") as f:
        f.write(data)


def shape_entry(i, n=16):
    rng = np.random.default_rng(i)
    pts = rng.normal(size=(n, 3)).astype(np.float32) * 0.05
    grasp = (np.arange(n) % 2).astype(np.float32)
    c, s = np.cos(0.3 * i), np.sin(0.3 * i)
    X = np.array([[c, -s, 0, 0.01], [s, c, 0, 0.02], [0, 0, 1, 0.1], [0, 0, 0, 1]])
    return {
        "shape_id": "shape%d" % i,
        "semantic class": "Mug",
        "affordance": ["grasp", "wrap_grasp"],
        "full_shape": {"coordinate": pts,
                       "label": {"grasp": grasp, "wrap_grasp": (1 - grasp).reshape(n, 1)}},
        "pose": {"grasp": [X, X.T.copy().T], "wrap_grasp": np.stack([X])},
    }


def main():
    os.makedirs(OUT, exist_ok=True)
    arange = np.arange(6, dtype=np.float32).reshape(2, 3)
    for p in range(6):
        write("arange_f4_p%d.pkl" % p, pickle.dumps(arange, protocol=p))
    dataset = [shape_entry(0), shape_entry(1)]
    for p in (2, 4, 5):
        write("3dap_p%d.pkl" % p, pickle.dumps(dataset, protocol=p))
    plain = {"none": None, "t": (True, False), "ints": [0, 255, 65535, -1, 2**40, -2**63],
             "f": -0.125, "s": "caf\u00e9 \U0001F600", "b": b"\x00\xff", "ba": bytearray(b"ab"),
             "empty": (b"", "", [], {}), 7: (1, 2, 3, 4)}
    for p in (0, 2, 4):
        write("plain_p%d.pkl" % p, pickle.dumps(plain, protocol=p))
    arrays = [np.array([True, False]), np.array([0, 255], dtype=np.uint8),
              np.array([-7, 2**30], dtype=np.int32), np.array([[-1, 2**40]], dtype=np.int64),
              np.ones((2, 3), order="F"), np.zeros((0, 3), dtype=np.float32),
              np.float32(1.5), np.int64(3)]
    for p in (2, 4, 5):
        write("dtypes_p%d.pkl" % p, pickle.dumps(arrays, protocol=p))
    write("truncated_p4.pkl", pickle.dumps(dataset, protocol=4)[:300])
    # Hostile: never unpickled here.
    write("os_system_p0.pkl", b"cos\nsystem\n(S'touch /tmp/affordbench-pwned'\ntR.")
    write("eval_p4.pkl", b"\x80\x04\x8c\x08builtins\x94\x8c\x04eval\x94\x93\x94\x8c\x031+1"
                         b"\x94\x85\x94R\x94.")
    write("popen_p2.pkl", b"\x80\x02csubprocess\nPopen\nq\x00]q\x01(X\x02\x00\x00\x00lsq\x02e"
                          b"\x85q\x03Rq\x04.")
    write("self_list_p2.pkl", b"\x80\x02]2a.")
    print("wrote %d seeds to %s" % (len(os.listdir(OUT)), OUT))


if __name__ == "__main__":
    sys.exit(main())
