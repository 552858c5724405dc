"""On a cluster: real ``dask scheduler`` and ``dask worker`` processes started with the recipe of docs/running.md
recipe, what they listen on, where the parts land, and workers that run another engine.

The recipe is read out of docs/running.md, so the commands a user copies are the ones tested.
"""
import os
import re
import shlex
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pytest

from engine.io import folder as F
from engine.io.report import inspect_folder
from engine.io.config import load_config
from engine.sweep.run import run_sweep

from folders import SMALL, error_line, frame, run_cli, write

ROOT = Path(__file__).resolve().parents[1]
ENGINE = ROOT / "engine"
RECIPE_PORT = "8786"


SLOW = SMALL.replace("t_end_s = 0.3", "t_end_s = 20.0").replace("block_size = 2", "block_size = 1").replace(
    "mu = [0.0, 0.3]", "mu = { start = 0.2, stop = 0.3, num = 10 }").replace(
    "speed_hz = [2.29, 5.0]", "speed_hz = [2.29, 2.5, 3.0, 3.5, 4.0, 4.5]")  # 60 blocks: about 15 s on two workers










def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def readme_recipe() -> dict[str, list[str]]:
    """The ``dask scheduler`` and ``dask worker`` commands of the one-machine recipe in docs/running.md."""
    text = (ROOT / "docs" / "running.md").read_text()
    section = text[text.index("## On a cluster"):]
    block = re.search(r"```sh\n(.*?)```", section, re.S).group(1)
    commands = {}
    for line in block.splitlines():
        words = shlex.split(line.split("#", 1)[0].replace("&", ""))
        if words[:2] in (["dask", "scheduler"], ["dask", "worker"]):
            commands[words[1]] = words
    assert set(commands) == {"scheduler", "worker"}, block
    return commands


def start(words, port, env=None, cwd=None):
    dask = str(Path(sys.executable).parent / "dask")
    argv = [dask, *[w.replace(RECIPE_PORT, str(port)) for w in words[1:]]]
    # A session of its own, so that stop() reaches a worker's nanny and the worker process it spawned.
    return subprocess.Popen(argv, cwd=cwd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)


def wait_for_port(port, timeout=60):
    deadline = time.time() + timeout
    while time.time() < deadline:
        try:
            socket.create_connection(("127.0.0.1", port), timeout=1).close()
            return
        except OSError:
            time.sleep(0.2)
    raise TimeoutError(f"nothing listens on {port}")


def wait_for_workers(address, n, timeout=90):
    from distributed import Client

    with Client(address, timeout=30) as client:
        client.wait_for_workers(n, timeout=timeout)


def stop(procs):
    """Kill the test's scheduler and workers with everything they started: a graceful shutdown
    took 8 s a cluster (the nannies' close timeouts), and nothing of theirs needs to survive."""
    for proc in reversed(procs):
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except ProcessLookupError:  # gone already
            pass
    for proc in procs:
        proc.wait(timeout=20)


@pytest.fixture
def cluster(tmp_path):
    """The recipe of docs/running.md: a scheduler and two workers, started in a folder of their own."""
    recipe = readme_recipe()
    home = tmp_path / "cluster_home"
    home.mkdir()
    port = free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = [start(recipe["scheduler"], port, cwd=home)]
    try:
        wait_for_port(port)
        procs += [start(recipe["worker"], port, cwd=home) for _ in range(2)]
        wait_for_workers(address, 2)
        yield address, home, procs
    finally:
        stop(procs)


# --------------------------------------------------------------------------- what listens where


def descendants(pids) -> set[int]:
    """``pids`` and every process below them (a worker's nanny starts the worker)."""
    parents = {}
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                stat = (entry / "stat").read_text()
            except OSError:
                continue
            parents[int(entry.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    tree, grew = set(pids), True
    while grew:
        more = {pid for pid, ppid in parents.items() if ppid in tree} - tree
        tree |= more
        grew = bool(more)
    return tree


def _address(hex_text: str) -> str:
    raw = bytes.fromhex(hex_text)
    if len(raw) == 4:
        return socket.inet_ntop(socket.AF_INET, raw[::-1])
    words = b"".join(raw[i:i + 4][::-1] for i in range(0, 16, 4))
    return socket.inet_ntop(socket.AF_INET6, words)


def listening(pids) -> list[tuple[int, str, int]]:
    """(pid, address, port) of every listening TCP socket the processes hold, from /proc."""
    inodes = {}
    for pid in pids:
        try:
            for fd in Path(f"/proc/{pid}/fd").iterdir():
                target = os.readlink(fd)
                if target.startswith("socket:["):
                    inodes[target[8:-1]] = pid
        except OSError:
            continue
    found = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        for line in Path(table).read_text().splitlines()[1:]:
            fields = line.split()
            local, state, inode = fields[1], fields[3], fields[9]
            if state == "0A" and inode in inodes:  # 0A: LISTEN
                host, port = local.split(":")
                found.append((inodes[inode], _address(host), int(port, 16)))
    return found


def test_the_readme_recipe_listens_on_loopback_only(tmp_path, cluster):
    address, home, procs = cluster
    config = write(tmp_path)
    assert run_cli("sweep", config, "--scheduler", address, "--out", tmp_path / "out", "--quiet") == 0
    tree = descendants([p.pid for p in procs])
    sockets = listening(tree)
    # the scheduler's comm and HTTP ports, and for each worker its nanny, its comm and its HTTP port
    assert len(sockets) >= 2 + 2 * 3, sockets
    exposed = [s for s in sockets if s[1] not in ("127.0.0.1", "::1")]
    assert not exposed, f"listening beyond loopback: {exposed}"


def test_without_the_dashboard_address_the_scheduler_would_listen_everywhere(tmp_path):
    """What the recipe's flag is for, shown on a real scheduler: the check above can fail."""
    recipe = readme_recipe()["scheduler"]
    at = recipe.index("--dashboard-address")
    bare = recipe[:at] + recipe[at + 2:]
    port = free_port()
    proc = start(bare, port, cwd=tmp_path)
    try:
        wait_for_port(port)
        deadline = time.time() + 30
        while time.time() < deadline and len(listening([proc.pid])) < 2:
            time.sleep(0.2)
        assert any(address == "0.0.0.0" for _, address, _ in listening([proc.pid]))
    finally:
        stop([proc])


# --------------------------------------------------------------------------- where the parts land


def test_cluster_parts_land_in_the_clients_folder(tmp_path, cluster):
    address, home, _ = cluster
    user = tmp_path / "user"
    user.mkdir()
    config = write(user)
    before = set(os.listdir(home))
    proc = subprocess.run([sys.executable, "-m", "engine", "sweep", config.name, "--scheduler", address, "--quiet"],
                          cwd=user, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    out = user / "results" / "small"  # the default, relative to the client's folder
    assert str(out) in proc.stdout and "4 computed" in proc.stdout
    assert set(os.listdir(home)) == before  # nothing landed where the workers run
    report = inspect_folder(out)
    assert report.complete and not report.problems, report.lines()
    local = tmp_path / "local"
    run_sweep(load_config(config), out=local, workers=2, progress=False)
    pd.testing.assert_frame_equal(frame(out), frame(local))


HYSTERESIS = """
name = "hyst"
[solver]
t_end_s = 1.0
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
mu = [0.02, 0.3]
[hysteresis]
speed_hz = [2.29, 3.0]
"""


def test_a_hysteresis_run_on_a_cluster_is_the_local_one(tmp_path, cluster):
    """``hysteresis --scheduler``: each chain a task on the workers, its part written by the client."""
    from engine.sweep.hysteresis import run_hysteresis

    address, home, _ = cluster
    config = write(tmp_path, HYSTERESIS, "hyst.toml")
    proc = subprocess.run([sys.executable, "-m", "engine", "hysteresis", str(config), "--scheduler", address,
                           "--out", str(tmp_path / "remote"), "--quiet"], capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert inspect_folder(tmp_path / "remote").complete
    run_hysteresis(load_config(config), out=tmp_path / "local", workers=2, progress=False)
    pd.testing.assert_frame_equal(frame(tmp_path / "remote"), frame(tmp_path / "local"))
    assert len(frame(tmp_path / "local")) == 2 * 4  # two chains of two speeds up and down


# --------------------------------------------------------------------------- another engine


def another_engine(tmp_path) -> dict:
    """The environment of a worker that imports a copy of the engine with one source file changed."""
    root = tmp_path / "other_install"
    shutil.copytree(ENGINE, root / "engine", ignore=shutil.ignore_patterns("__pycache__"))
    cases = root / "engine" / "cases.py"
    cases.write_text(cases.read_text() + "\n# another engine: one comment more\n")
    return {**os.environ, "PYTHONPATH": str(root)}


def test_a_worker_of_another_engine_is_refused_when_connecting(tmp_path, capsys, cluster):
    address, home, procs = cluster
    port = int(address.rsplit(":", 1)[1])
    procs.append(start(readme_recipe()["worker"], port, env=another_engine(tmp_path), cwd=home))
    wait_for_workers(address, 3)
    out = tmp_path / "out"
    assert run_cli("sweep", write(tmp_path), "--scheduler", address, "--out", out, "--quiet") == 2
    line = error_line(capsys.readouterr().err)
    assert "runs another engine (source fingerprint" in line and "install the same rubmap" in line, line
    assert re.search(r"worker tcp://127\.0\.0\.1:\d+ runs", line), line
    assert not out.exists()  # refused before anything was written


def test_a_worker_of_another_engine_that_joins_during_the_run_is_refused(tmp_path, capsys, cluster):
    address, home, procs = cluster
    port = int(address.rsplit(":", 1)[1])
    out = tmp_path / "out"
    config = write(tmp_path, SLOW, "slow.toml")
    env = another_engine(tmp_path)
    cmd = [sys.executable, "-m", "engine", "sweep", str(config), "--scheduler", address, "--out", str(out), "--quiet"]
    run = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        deadline = time.time() + 120
        while time.time() < deadline and not list(out.glob("part-*.parquet")):
            time.sleep(0.05)
        assert list(out.glob("part-*.parquet")), "the run wrote no part"
        procs.append(start(readme_recipe()["worker"], port, env=env, cwd=home))
        _, err = run.communicate(timeout=300)
    finally:
        if run.poll() is None:
            run.kill()
    assert run.returncode == 2, err
    line = error_line(err)
    assert "joined during the run and runs another engine" in line and "a rerun resumes" in line, line
    report = inspect_folder(out)
    assert not report.problems and not report.damaged  # the parts written so far are whole and listed
    assert 0 < report.n_rows < 60


def test_a_block_from_another_engine_is_refused(tmp_path):
    """The last line of defence, should a block come back from an engine the checks missed."""
    from engine.sweep.grid import Plan
    from engine.sweep.run import SchedulerError, commit_block, compute_block

    config = load_config(write(tmp_path))
    plan = Plan(config)
    digests = plan.digests()
    table, summary = compute_block(config, plan.blocks[0])
    with F.OutputFolder(tmp_path / "out", "sweep", {"fingerprint": config.fingerprint}) as out:
        with pytest.raises(SchedulerError, match="another engine"):
            commit_block(out, table, {**summary, "engine": {**summary["engine"], "fingerprint": "0" * 16}}, digests[0])
        with pytest.raises(RuntimeError, match="other cases"):
            commit_block(out, table, summary, digests[1])
        assert not list(out.path.glob("part-*"))  # neither was written
        commit_block(out, table, summary, digests[0])
        assert [e["file"] for e in out.entries.values()] == ["part-00000.parquet"]


# --------------------------------------------------------------------------- unusable schedulers


@pytest.mark.parametrize("address, words", [
    ("tcp://127.0.0.1:{port}", ["no scheduler answers"]),
    ("nonsense", ["not a scheduler address"]),
    ("bogus://x:1", ["not a scheduler address", "bogus"]),
    ("tls://127.0.0.1:{port}", ["needs this client's certificates", "distributed.comm.tls.ca-file",
                                "distributed.comm.tls.client.cert"]),
])
def test_an_unusable_scheduler_is_one_line_and_writes_nothing(tmp_path, capsys, address, words):
    config = write(tmp_path)
    t0 = time.time()
    code = run_cli("sweep", config, "--out", tmp_path / "out", "--scheduler", address.format(port=free_port()))
    err = error_line(capsys.readouterr().err)
    assert code == 2 and err.startswith("error: --scheduler")
    assert all(w in err for w in words), err
    assert not (tmp_path / "out").exists()
    assert time.time() - t0 < 20  # refused, not left to time out for minutes


def test_a_tls_scheduler_without_certificates_is_one_line_from_the_command_line(tmp_path):
    proc = subprocess.run([sys.executable, "-m", "engine", "sweep", str(write(tmp_path)), "--scheduler",
                           f"tls://127.0.0.1:{free_port()}"], cwd=tmp_path, capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2 and proc.stderr.count("\n") == 2, proc.stderr  # the announcement and the error
    assert proc.stderr.splitlines()[-1].startswith("error: --scheduler") and "Traceback" not in proc.stderr
