"""The engine and its tests read clearly to a linter: no undefined or unused names, no function
with more than 15 paths through it, none in the engine over 80 lines."""
import ast
import pathlib
import subprocess
import sys

ROOT = pathlib.Path(__file__).parents[1]


def test_ruff_finds_nothing():
    # pyproject.toml's [tool.ruff.lint] chooses the rules: pyflakes and syntax errors.
    result = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "engine", "tests"], cwd=ROOT,
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0, result.stdout + result.stderr


#: The longest function the engine holds: a longer one does more than one job.
MAX_FUNCTION_LINES = 80


def long_functions(root: pathlib.Path, limit: int = MAX_FUNCTION_LINES) -> list[str]:
    """``file:line name (lines)`` of every function under ``root`` longer than ``limit`` lines."""
    found = []
    for path in sorted(root.rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                length = node.end_lineno - node.lineno + 1
                if length > limit:
                    found.append(f"{path.relative_to(root.parent)}:{node.lineno} {node.name} ({length} lines)")
    return found


def test_no_function_in_the_engine_is_over_80_lines():
    assert long_functions(ROOT / "engine") == []


def test_a_long_or_tangled_function_is_caught(tmp_path):
    # The two checks above would pass vacuously if they read nothing.
    body = "".join(f"    if x == {i}:\n        x += 1\n" for i in range(41))
    (tmp_path / "long.py").write_text("def f(x):\n" + body + "    return x\n")
    assert long_functions(tmp_path) == [f"{tmp_path.name}/long.py:1 f (84 lines)"]
    result = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--config",
                             str(ROOT / "pyproject.toml"), str(tmp_path / "long.py")],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 1 and "C901" in result.stdout


def test_an_undefined_name_is_caught(tmp_path):
    # The check above would pass vacuously if ruff read no files or no rules.
    (tmp_path / "bad.py").write_text("def f():\n    return P_NOT_DEFINED\n")
    result = subprocess.run([sys.executable, "-m", "ruff", "check", "--no-cache", "--config",
                             str(ROOT / "pyproject.toml"), str(tmp_path / "bad.py")],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 1 and "F821" in result.stdout


def test_every_kernel_source_keys_the_cache_and_the_results():
    # A jitted module the fingerprints miss would let a stale compiled kernel, or a result computed
    # by another engine, pass for this one's.
    from engine._jit import KERNEL_SOURCES
    from engine.io.parquet import RESULT_SOURCES

    engine_dir = ROOT / "engine"
    kernels = {path for path in engine_dir.rglob("*.py") if "@jit" in path.read_text() or "@hot" in path.read_text()}
    kernels -= {engine_dir / "bench.py", engine_dir / "sweep" / "bench.py"}  # timing harnesses, not results
    for patterns in (KERNEL_SOURCES, RESULT_SOURCES):
        keyed = {path for pattern in patterns for path in engine_dir.glob(pattern)}
        assert kernels <= keyed, sorted(str(p.relative_to(engine_dir)) for p in kernels - keyed)
