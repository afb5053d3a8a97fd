"""The Python API's arguments: each wrong one is a BadInput naming it, before Taichi is touched."""
import subprocess
import sys

import numpy as np
import pytest

from tifluid.geometry import meshes
from tifluid.config.arguments import check_simulation_args
from tifluid.core.errors import BadInput

V, F = meshes.octasphere(1)  # 18 vertices, 32 faces, 48 edges
GOOD = dict(vertices=V, faces=F, kg=1.0, ke=1.0, maxdisp=0.05, box=(8, 8, 8), dtype="f32", arch="cpu",
            edge_inv_ke=None, repulsion="direct", theta=0.5, threads=None)


def check(**changes):
    return check_simulation_args(**(GOOD | changes))


BAD = [  # (argument, value, a word the message must contain)
    ("faces", F.astype(float), "integer"),
    ("faces", np.hstack([F, F[:, :1]]), "(F, 3)"),
    ("faces", F.reshape(-1), "(F, 3)"),
    ("faces", F[:0], "at least one"),
    ("faces", [], "(F, 3)"),
    ("faces", np.where(F == 0, len(V), F), f"0..{len(V) - 1}"),
    ("faces", np.where(F == 0, -1, F), "-1"),
    ("faces", F.astype(bool), "integer"),
    ("faces", [[0, 1], [1, 2, 3]], "array"),
    ("vertices", V[:, :2], "(N, 3)"),
    ("vertices", V.astype(str), "real numbers"),
    ("vertices", V.astype(complex), "real numbers"),
    ("vertices", np.where(np.arange(len(V))[:, None] == 3, np.nan, V), "vertex 3"),
    ("vertices", V[:0], "N >= 1"),
    ("vertices", "sphere", "(N, 3)"),
    ("kg", -1, "kg"), ("kg", 0.0, "kg"), ("kg", float("inf"), "kg"), ("kg", "1", "kg"), ("kg", True, "kg"),
    ("ke", -2.5, "ke"), ("ke", None, "ke"),
    ("maxdisp", float("nan"), "maxdisp"), ("maxdisp", 0, "maxdisp"),
    ("box", (8, 8), "box"), ("box", (8, -8, 8), "box[1]"), ("box", (8, 0, 8), "box[1]"), ("box", 8, "box"),
    ("box", ("a", "b", "c"), "box"), ("box", (8, 8, float("inf")), "box[2]"),
    ("dtype", "f16", "dtype"), ("dtype", np.float32, "dtype"),
    ("arch", "tpu", "arch"),
    ("edge_inv_ke", np.ones(47), "(48,)"), ("edge_inv_ke", np.ones((48, 1)), "(48,)"),
    ("edge_inv_ke", -np.ones(48), "edge 0"), ("edge_inv_ke", np.full(48, np.nan), ">= 0"),
    ("repulsion", "fmm", "repulsion"), ("repulsion", "auto", "repulsion"),
    ("theta", 1.0, "theta"), ("theta", -0.1, "theta"),
    ("threads", -3, "threads"), ("threads", 2.0, "threads"), ("threads", 5000, "threads"), ("threads", True, "threads"),
]


@pytest.mark.parametrize("name, value, word", BAD, ids=[f"{n}-{i}" for i, (n, _, _) in enumerate(BAD)])
def test_a_wrong_argument_is_named(name, value, word):
    with pytest.raises(BadInput) as info:
        check(**{name: value})
    message = str(info.value)
    assert message.startswith(name.split("[")[0]) and word in message
    assert "\n" not in message


def test_good_arguments_come_back_clean():
    v, f, w = check(vertices=V.tolist(), faces=F.astype(np.int64).tolist(), edge_inv_ke=np.ones(48), threads=0)
    assert v.dtype == np.float64 and v.flags.c_contiguous and np.array_equal(v, V)
    assert f.dtype == np.int32 and f.flags.c_contiguous and np.array_equal(f, F)
    assert w.dtype == np.float64 and np.array_equal(w, np.ones(48))
    assert check()[2] is None
    for theta in (0, 0.95):
        check(theta=theta, repulsion="barnes-hut", dtype="f64", arch="gpu", threads=4)


def test_checks_run_without_taichi():
    code = ("import sys, numpy as np\n"
            "from tifluid.config.arguments import check_simulation_args\n"
            "from tifluid.core.errors import BadInput\n"
            "try:\n    check_simulation_args(np.zeros((4, 3)), np.zeros((0, 3), int), 1, 1, 0.1)\n"
            "except BadInput as e:\n    print(e)\n"
            "print('taichi' in sys.modules)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60).stdout
    assert out.splitlines() == ["faces: expected at least one triangle, got none", "False"]
