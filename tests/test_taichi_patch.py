"""tifluid's stand-in for Taichi's get_pos_info (tifluid.kernels.runtime._position) keeps a user's
own compile errors pointing at their file, line and function; it applies only on the Taichi
versions it was checked against, and TIFLUID_TAICHI_PATCH=0 turns it off."""
import os
import subprocess
import sys
import textwrap
import types
from pathlib import Path

import pytest

from tifluid.kernels import runtime

ROOT = Path(__file__).resolve().parent.parent

USER_KERNELS = '''\
import taichi as ti

field = ti.field(ti.f32, shape=4)


@ti.kernel
def undefined_name():
    for i in field:
        field[i] = 1.0 + not_defined_anywhere


@ti.kernel
def mistyped():
    for i in field:
        v = ti.math.vec3(1.0)
        field[i] = v + ti.math.vec2(2.0)
'''
# kernel -> (line, the source line, what Taichi says)
ERRORS = {"undefined_name": (9, "field[i] = 1.0 + not_defined_anywhere", 'Name "not_defined_anywhere" is not defined'),
          "mistyped": (16, "field[i] = v + ti.math.vec2(2.0)", "unsupported operand type(s) for '+'")}

RUN_KERNELS = textwrap.dedent('''\
    import sys
    from tifluid.kernels import runtime
    from taichi.lang.ast import ast_transformer_utils as utils
    runtime.init("cpu")
    print("patched", runtime.TAICHI_PATCHED, utils.ASTTransformerContext.get_pos_info is runtime._position)
    sys.path.insert(0, sys.argv[1])
    import user_kernels
    for name in sys.argv[2:]:
        try:
            getattr(user_kernels, name)()
        except Exception as exc:
            print("=====", name, type(exc).__name__)
            print(exc)
        else:
            print("=====", name, "no error")
''')


def run(code, *args, tmp_path, **env):
    env = dict(os.environ, PYTHONPATH=str(ROOT), TI_OFFLINE_CACHE_FILE_PATH=str(tmp_path / "ticache"), **env)
    proc = subprocess.run([sys.executable, "-c", code, *args], cwd=tmp_path, env=env, capture_output=True,
                          text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    return proc.stdout


@pytest.mark.parametrize("setting", ["1", "0"])
def test_a_compile_error_in_a_users_kernel_names_its_file_line_and_function(tmp_path, setting):
    user = tmp_path / "user" / "user_kernels.py"
    user.parent.mkdir()
    user.write_text(USER_KERNELS)
    out = run(RUN_KERNELS, str(user.parent), *ERRORS, tmp_path=tmp_path, TIFLUID_TAICHI_PATCH=setting)
    first, *reports = out.split("===== ")
    patched = setting != "0" and runtime.TAICHI_PATCHED  # on another Taichi it never applies
    assert first.split() == ["patched", str(patched), str(patched)]
    reports = {r.split()[0]: r for r in reports}
    assert set(reports) == set(ERRORS)
    for name, (line, source, says) in ERRORS.items():
        report = reports[name]
        assert "no error" not in report.splitlines()[0]
        assert f'File "{user}", line {line}, in {name}:\n' in report, report
        assert source in report and says in report, report
        carets = any(set(ln.strip()) == {"^"} for ln in report.splitlines())
        assert carets == (not patched), report  # Taichi's own draws them; the stand-in drops them


def test_the_patch_applies_on_the_installed_taichi_only_if_it_was_checked_against_it():
    from taichi.lang.ast import ast_transformer_utils as utils

    checked = tuple(runtime.ti.__version__)[:3] in runtime.PATCHED_TAICHI
    assert runtime.TAICHI_PATCHED == (checked and os.environ.get("TIFLUID_TAICHI_PATCH") != "0")
    assert (utils.ASTTransformerContext.get_pos_info is runtime._position) == runtime.TAICHI_PATCHED


def test_the_patch_is_skipped_on_another_taichi_version(tmp_path):
    code = textwrap.dedent('''\
        import taichi
        taichi.__version__ = (1, 8, 0)
        from taichi.lang.ast import ast_transformer_utils as utils
        original = utils.ASTTransformerContext.get_pos_info
        from tifluid.kernels import runtime
        print(runtime.TAICHI_PATCHED, utils.ASTTransformerContext.get_pos_info is original)
    ''')
    assert run(code, tmp_path=tmp_path).split() == ["False", "True"]


class _Context:
    """Stands for Taichi's ASTTransformerContext: the attributes `_position` reads."""

    def __init__(self, file=None, src=None, start_lineno=1, func=None):
        self.file, self.src, self.lineno_offset, self.func = file, src, start_lineno - 1, func

    def get_pos_info(self, node):
        return f"{self.file} {node.lineno + self.lineno_offset} {self.func.func.__name__} {self.src}"


class _Renamed:
    """A Taichi whose context no longer has `lineno_offset`."""

    def __init__(self, file=None, src=None):
        self.file, self.src, self.func = file, src, None

    def get_pos_info(self, node):
        return f"{self.file} {node.lineno} {self.func.func.__name__} {self.src}"


@pytest.mark.parametrize("version, context, applies", [
    ((1, 7, 4), _Context, True),
    ((1, 7, 3), _Context, True),
    ((1, 8, 0), _Context, False),
    ((1, 7, 2), _Context, False),
    ((2, 0, 0), _Context, False),
    ((1, 7, 4), _Renamed, False),
    ((1, 7, 4), None, False),
])
def test_the_version_and_attribute_checks_gate_the_patch(monkeypatch, version, context, applies):
    fake = None if context is None else type("ASTTransformerContext", (context,), {})
    original = None if fake is None else fake.get_pos_info
    monkeypatch.setattr(runtime, "_ast_utils", types.SimpleNamespace(ASTTransformerContext=fake))
    monkeypatch.setattr(runtime.ti, "__version__", version)
    monkeypatch.delenv("TIFLUID_TAICHI_PATCH", raising=False)
    assert runtime._patch_taichi() is applies
    if fake is not None:
        assert (fake.get_pos_info is runtime._position) is applies
        fake.get_pos_info = original
        monkeypatch.setenv("TIFLUID_TAICHI_PATCH", "0")
        assert runtime._patch_taichi() is False and fake.get_pos_info is original


def test_a_version_check_that_says_no_leaves_taichi_alone(monkeypatch):
    fake = type("ASTTransformerContext", (_Context,), {})
    monkeypatch.setattr(runtime, "_ast_utils", types.SimpleNamespace(ASTTransformerContext=fake))
    monkeypatch.setattr(runtime, "_position_fits", lambda version, context: False)
    assert runtime._patch_taichi() is False and fake.get_pos_info is _Context.get_pos_info
