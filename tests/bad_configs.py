"""A corpus of bad configs, one for each kind of mistake (and a few hostile ones).

Each entry is a config (text, or bytes for files that are not text), the key (or phrase) its
error must name, and the commands it is run through.  ``tests/test_bad_configs.py`` runs every
entry and requires exit 2, that key and the file named, no traceback, and nothing written.

Most entries are one edit of ``BASE``, a valid sweep that exercises every table.
"""
from dataclasses import dataclass

BASE = """\
name = "corpus"
block_size = 4
[fixed]
gap_mm = 0.9
[solver]
t_end_s = 0.2
[classify]
rolling_slip_max = 0.1
[initial.push]
radius_mm = 0.5
whirl_hz = 1.0
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.fixed]
C_c = 0.1
[grid.solver]
rtol = 1e-6
[grid.axes]
mu = [0.0, 0.1]
speed_hz = [2.29]
initial = ["rest", "push"]
"""

BOUNDARY = """\
name = "corpus"
[solver]
t_end_s = 0.2
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
speed_hz = [2.29]
[boundary]
axis = "mu"
start = 0.0
stop = 0.3
coarse = 4
tolerance = 0.02
predicate = "backward"
"""

HYSTERESIS = """\
name = "corpus"
[solver]
t_end_s = 0.2
[[grid]]
name = "cs"
drive = "constant_speed"
[grid.axes]
mu = [0.02]
[hysteresis]
speed_hz = [2.29, 3.0]
"""

ALL = ("sweep", "boundary", "hysteresis")


@dataclass(frozen=True)
class Bad:
    id: str
    content: str | bytes
    key: str  # what the error must name
    commands: tuple = ALL
    as_folder: bool = False  # the "config" is a folder
    as_fifo: bool = False  # the "config" is a named pipe (reading it would block)


def edit(base: str, old: str, new: str) -> str:
    assert old in base, old
    return base.replace(old, new, 1)


def top(line: str, base: str = BASE) -> str:
    """``line`` added at the top level (before the first table)."""
    return line + "\n" + base


def table(name: str, line: str, base: str = BASE) -> str:
    """``line`` added at the start of ``[name]``."""
    return edit(base, f"[{name}]\n", f"[{name}]\n{line}\n")


def grid_axes(line: str) -> str:
    return table("grid.axes", line, edit(BASE, 'initial = ["rest", "push"]\n', ""))


def no_initial() -> str:
    return edit(BASE, 'initial = ["rest", "push"]\n', "")


def ensemble(line: str, base: str = BASE) -> str:
    """``base`` with an [ensemble] of 3 replicas and ``line`` (its perturbation)."""
    return base + f"[ensemble]\nreplicas = 3\n{line}\n"


def hunt_crossley(base: str = BASE) -> str:
    """``base`` under Hunt and Crossley's law (the Kelvin-Voigt C_c of its grid removed)."""
    return table("fixed", 'contact_law = "hunt_crossley"', edit(base, "[grid.fixed]\nC_c = 0.1\n", ""))


CORPUS = [
    # -- the file itself
    Bad("not-utf8", b"name = \"caf\xe9\"\n", "not UTF-8"),
    Bad("binary", bytes(range(256)) * 4, "not UTF-8"),
    Bad("nul-bytes", b"name = \"x\"\x00\x00\n", "not valid TOML"),
    Bad("not-toml", "name = [unclosed\n", "not valid TOML"),
    Bad("deep-nesting", "a = " + "[" * 5000 + "]" * 5000 + "\n", "not valid TOML"),
    Bad("empty-file", "", "name"),
    Bad("folder", "", "a folder, not a config file", as_folder=True),
    # -- top level
    Bad("unknown-top-key", top('nmae = "x"'), "nmae"),
    Bad("name-missing", edit(BASE, 'name = "corpus"\n', ""), "name"),
    Bad("name-number", edit(BASE, 'name = "corpus"', "name = 3"), "name"),
    Bad("name-empty", edit(BASE, 'name = "corpus"', 'name = ""'), "name"),
    Bad("name-dotdot", edit(BASE, 'name = "corpus"', 'name = ".."'), "name"),
    Bad("name-dot", edit(BASE, 'name = "corpus"', 'name = "."'), "name"),
    Bad("name-slash", edit(BASE, 'name = "corpus"', 'name = "a/b"'), "name"),
    Bad("name-abs", edit(BASE, 'name = "corpus"', 'name = "/tmp/x"'), "name"),
    Bad("name-backslash", edit(BASE, 'name = "corpus"', r'name = "a\\b"'), "name"),
    Bad("name-nul", edit(BASE, 'name = "corpus"', r'name = "a\u0000b"'), "name"),
    Bad("name-300", edit(BASE, 'name = "corpus"', f'name = "{"x" * 300}"'), "name"),
    Bad("name-hidden", edit(BASE, 'name = "corpus"', 'name = ".hidden"'), "name"),
    Bad("name-padded", edit(BASE, 'name = "corpus"', 'name = " padded"'), "name"),
    Bad("name-tab", edit(BASE, 'name = "corpus"', r'name = "a\tb"'), "name"),
    Bad("name-newline", edit(BASE, 'name = "corpus"', r'name = "a\nb"'), "name"),
    Bad("name-escape", edit(BASE, 'name = "corpus"', r'name = "x\u001b[31m"'), "name"),
    Bad("name-list", edit(BASE, 'name = "corpus"', 'name = ["a"]'), "name"),
    Bad("description-number", top("description = 3"), "description"),
    Bad("block-size-0", edit(BASE, "block_size = 4", "block_size = 0"), "block_size"),
    Bad("block-size-negative", edit(BASE, "block_size = 4", "block_size = -1"), "block_size"),
    Bad("block-size-float", edit(BASE, "block_size = 4", "block_size = 1.5"), "block_size"),
    Bad("block-size-string", edit(BASE, "block_size = 4", 'block_size = "4"'), "block_size"),
    Bad("block-size-bool", edit(BASE, "block_size = 4", "block_size = true"), "block_size"),
    Bad("max-cases-0", top("max_cases = 0"), "max_cases"),
    Bad("max-cases-string", top('max_cases = "many"'), "max_cases"),
    Bad("output-number", top("output = 3"), "output"),
    Bad("output-empty", top('output = ""'), "output"),
    Bad("output-is-a-file", top('output = "corpus.toml"'), "output", ("sweep",)),
    Bad("output-under-a-file", top('output = "corpus.toml/sub"'), "output", ("sweep",)),
    Bad("output-proc", top('output = "/proc/rubmap"'), "output", ("sweep",)),
    Bad("output-sys", top('output = "/sys/rubmap"'), "output", ("sweep",)),
    Bad("output-dev", top('output = "/dev/null"'), "output", ("sweep",)),
    Bad("output-long-name", top(f'output = "{"y" * 300}"'), "output", ("sweep",)),
    Bad("output-nul", top(r'output = "a\u0000b"'), "output"),
    # -- a table where one belongs
    Bad("fixed-number", edit(BASE, "[fixed]\ngap_mm = 0.9\n", "fixed = 3\n"), "fixed"),
    Bad("fixed-string", edit(BASE, "[fixed]\ngap_mm = 0.9\n", 'fixed = "gap"\n'), "fixed"),
    Bad("fixed-list", edit(BASE, "[fixed]\ngap_mm = 0.9\n", "fixed = [1, 2]\n"), "fixed"),
    Bad("fixed-bool", edit(BASE, "[fixed]\ngap_mm = 0.9\n", "fixed = true\n"), "fixed"),
    Bad("solver-number", top("solver = 3", edit(BASE, "[solver]\nt_end_s = 0.2\n", "")), "solver"),
    Bad("solver-float", top("solver = 1.5", edit(BASE, "[solver]\nt_end_s = 0.2\n", "")), "solver"),
    Bad("classify-number", top("classify = 3", edit(BASE, "[classify]\nrolling_slip_max = 0.1\n", "")), "classify"),
    Bad("classify-bool", top("classify = false", edit(BASE, "[classify]\nrolling_slip_max = 0.1\n", "")), "classify"),
    Bad("initial-number", top("initial = 3", no_initial().replace("[initial.push]\nradius_mm = 0.5\nwhirl_hz = 1.0\n", "")),
        "initial"),
    Bad("initial-list", top("initial = [1]", no_initial().replace("[initial.push]\nradius_mm = 0.5\nwhirl_hz = 1.0\n", "")),
        "initial"),
    Bad("initial-state-number", edit(BASE, "[initial.push]\nradius_mm = 0.5\nwhirl_hz = 1.0\n", "[initial]\npush = 3\n"),
        "initial.push"),
    Bad("grid-number", 'name = "corpus"\ngrid = 3\n', "grid"),
    Bad("grid-table", 'name = "corpus"\n[grid]\nname = "cs"\n', "grid"),
    Bad("grid-empty-list", 'name = "corpus"\ngrid = []\n', "grid"),
    Bad("grid-list-of-number", 'name = "corpus"\ngrid = [1]\n', "grid[0]"),
    Bad("grid-missing", 'name = "corpus"\n[fixed]\nmu = 0.1\n', "grid"),
    Bad("boundary-number", top("boundary = 3"), "boundary"),
    Bad("hysteresis-number", top("hysteresis = 3"), "hysteresis"),
    Bad("grid-fixed-number", edit(BASE, "[grid.fixed]\nC_c = 0.1\n", "").replace('drive = "constant_speed"\n',
        'drive = "constant_speed"\nfixed = 3\n'), "grid[0].fixed"),
    Bad("grid-solver-number", edit(BASE, "[grid.solver]\nrtol = 1e-6\n", "").replace('drive = "constant_speed"\n',
        'drive = "constant_speed"\nsolver = 3\n'), "grid[0].solver"),
    Bad("grid-axes-number", edit(BASE, '[grid.axes]\nmu = [0.0, 0.1]\nspeed_hz = [2.29]\ninitial = ["rest", "push"]\n',
        "").replace('drive = "constant_speed"\n', 'drive = "constant_speed"\naxes = 3\n'), "grid[0].axes"),
    Bad("grid-axes-empty", edit(BASE, 'mu = [0.0, 0.1]\nspeed_hz = [2.29]\ninitial = ["rest", "push"]\n', ""),
        "grid[0].axes"),
    # -- fixed parameters, named where they are
    Bad("fixed-negative", table("fixed", "k_b = -1.0"), "fixed.k_b"),
    Bad("fixed-nan", table("fixed", "k_b = nan"), "fixed.k_b"),
    Bad("fixed-inf", table("fixed", "k_b = inf"), "fixed.k_b"),
    Bad("fixed-string-value", table("fixed", 'k_b = "stiff"'), "fixed.k_b"),
    Bad("fixed-unknown", table("fixed", "gap = 1.0"), "fixed.gap"),
    Bad("fixed-drive", table("fixed", 'drive = "motor"'), "fixed.drive"),
    Bad("fixed-zero-gap", edit(BASE, "gap_mm = 0.9", "gap_mm = 0.0"), "fixed.gap_mm"),
    Bad("fixed-negative-mu", table("fixed", "mu = -0.1"), "fixed.mu"),
    Bad("fixed-ring-half", table("fixed", "ring = 0.5"), "fixed.ring"),
    Bad("fixed-contact-model", table("fixed", 'contact_model = "magic"'), "fixed.contact_model"),
    Bad("fixed-contact-law", table("fixed", 'contact_law = "hertz"'), "fixed.contact_law"),
    Bad("fixed-ring-name", table("fixed", 'ring = "wobbly"'), "fixed.ring"),
    Bad("fixed-ring-code", table("fixed", "ring = 3"), "fixed.ring"),
    # -- the rig as built, its support, its material, its drive
    Bad("fixed-rig-unknown", table("fixed", 'rig = "lab"'), "fixed.rig"),
    Bad("fixed-rig-number", table("fixed", "rig = 1"), "fixed.rig"),
    Bad("fixed-rig-width-negative", table("fixed", 'rig = "paper"\nring_width_mm = -3.0'), "fixed.ring_width_mm"),
    Bad("fixed-rig-width-huge", table("fixed", 'rig = "paper"\nring_width_mm = 5000.0'), "fixed.ring_width_mm"),
    Bad("fixed-rig-width-without-rig", table("fixed", "ring_width_mm = 30.0"), "fixed.ring_width_mm"),
    Bad("fixed-rig-with-its-ring", table("fixed", 'rig = "paper"\nring = "fixed"'), "fixed.ring"),
    Bad("axis-rig", grid_axes('rig = ["paper"]'), "grid[0].axes.rig"),
    Bad("axis-rig-misspelt", table("fixed", 'rig = "paper"', grid_axes("rig_width_mm = [20.0]")),
        "grid[0].axes.rig_width_mm"),
    Bad("axis-ring-width", grid_axes("ring_width_mm = [20.0, 40.0]"), "grid[0].axes.ring_width_mm"),
    Bad("fixed-support-damping-negative", table("fixed", 'ring = "flexible"\nc_s = -1.0'), "fixed.c_s"),
    Bad("fixed-support-stiffness-zero", table("fixed", 'ring = "flexible"\nk_s = 0.0'), "fixed.k_s"),
    Bad("fixed-ring-mass-zero", table("fixed", 'ring = "flexible"\nm_s = 0.0'), "fixed.m_s"),
    Bad("fixed-poisson-ratio", table("fixed", "poisson_ratio = 0.6"), "fixed.poisson_ratio"),
    Bad("fixed-youngs-modulus", table("fixed", "youngs_modulus_pa = 1.0"), "fixed.youngs_modulus_pa"),
    Bad("fixed-yield-negative", table("fixed", "yield_strength_pa = -1.0"), "fixed.yield_strength_pa"),
    Bad("fixed-contact-width-zero", table("fixed", "contact_width_mm = 0.0"), "fixed.contact_width_mm"),
    Bad("fixed-shaft-diameter-zero", table("fixed", "shaft_diameter_mm = 0.0"), "fixed.shaft_diameter_mm"),
    Bad("fixed-material-unknown", table("fixed", 'material = "wood"'), "fixed.material"),
    Bad("fixed-limit-without-material", table("fixed", 'material = "none"\nyield_strength_pa = 4e8'),
        "fixed.yield_strength_pa"),
    Bad("controlled-speed-target", edit(BASE, 'drive = "constant_speed"', 'drive = "controlled"').replace(
        "[grid.solver]\n", "[grid.solver]\nstop_speed_ratio = 2.0\n"), "grid[0].solver.stop_speed_ratio", ("sweep",)),
    Bad("controlled-hold", edit(BASE, 'drive = "constant_speed"', 'drive = "controlled"').replace(
        "[grid.solver]\n", "[grid.solver]\nhold_s = 2.0\n"), "grid[0].solver.hold_s", ("sweep",)),
    Bad("controlled-response-zero", edit(BASE, 'drive = "constant_speed"', 'drive = "controlled"').replace(
        "[grid.fixed]\n", "[grid.fixed]\ndrive_response_s = 0.0\n"), "grid[0].fixed.drive_response_s", ("sweep",)),
    Bad("constant-speed-response", table("grid.fixed", "drive_response_s = 0.1"), "grid[0].fixed.drive_response_s"),
    Bad("fixed-restitution", table("fixed", 'contact_law = "hunt_crossley"\nrestitution = 1.5'), "fixed.restitution"),
    Bad("fixed-hc-exponent", table("fixed", "hc_exponent = 0.5"), "fixed.hc_exponent"),
    Bad("fixed-hc-damping", table("fixed", 'hc_damping = "viscous"'), "fixed.hc_damping"),
    Bad("fixed-ring-mass", table("fixed", 'ring = "flexible"\nm_s = 0.0'), "fixed.m_s"),
    Bad("fixed-stribeck-printed", table("fixed", 'friction = "stribeck"\ncontact_model = "paper"'), "friction"),
    Bad("fixed-damping-twice", table("fixed", "c_b = 0.1\nzeta_b = 0.01"), "fixed.zeta_b"),
    Bad("fixed-gap-twice", table("fixed", "gap_m = 0.001"), "fixed.gap_m"),
    Bad("fixed-diverge-inside-gap", table("fixed", "diverge_radius_m = 0.0005"), "fixed.diverge_radius_m"),
    Bad("fixed-1e400", table("fixed", "k_b = 1e400"), "fixed.k_b"),
    Bad("fixed-huge-int", table("fixed", "k_b = " + "9" * 400), "fixed.k_b"),
    Bad("fixed-table-value", table("fixed", "mu = { a = 1 }"), "fixed.mu"),
    Bad("fixed-list-value", table("fixed", "mu = [0.1]"), "fixed.mu"),
    Bad("fixed-deep-value", table("fixed", "mu = { a = { b = { c = { d = 1 } } } }"), "fixed.mu"),
    Bad("grid-fixed-negative", table("grid.fixed", "k_t = -1.0"), "grid[0].fixed.k_t"),
    Bad("grid-fixed-speed-zero", table("grid.fixed", "speed_hz = 0.0", edit(BASE, "speed_hz = [2.29]\n", "")),
        "grid[0].fixed.speed_hz"),
    Bad("grid-fixed-unknown", table("grid.fixed", "frob = 1.0"), "grid[0].fixed.frob"),
    Bad("grid-fixed-gap-twice", table("grid.fixed", "gap_m = 0.001"), "grid[0].fixed.gap_m"),
    Bad("fixed-start-with-initial-axis", table("fixed", "x0_m = 0.0001"), "grid[0].axes.initial"),
    # -- solver settings
    Bad("solver-unknown", table("solver", "rtl = 1e-6"), "solver.rtl"),
    Bad("solver-rtol-2", table("solver", "rtol = 2.0", edit(BASE, "[grid.solver]\nrtol = 1e-6\n", "")), "solver.rtol"),
    Bad("solver-rtol-0", table("solver", "rtol = 0.0", edit(BASE, "[grid.solver]\nrtol = 1e-6\n", "")), "solver.rtol"),
    Bad("solver-t-end-negative", edit(BASE, "t_end_s = 0.2", "t_end_s = -1.0"), "solver.t_end_s"),
    Bad("solver-t-end-string", edit(BASE, "t_end_s = 0.2", 't_end_s = "long"'), "solver.t_end_s"),
    Bad("solver-max-steps-float", table("solver", "max_steps = 1.5"), "solver.max_steps"),
    Bad("solver-window-1", table("solver", "window_start_fraction = 1.0"), "solver.window_start_fraction"),
    Bad("solver-window-negative", table("solver", "window_start_fraction = -0.1"), "solver.window_start_fraction"),
    Bad("solver-peak-drop-0", table("solver", "peak_drop_fraction = 0.0"), "solver.peak_drop_fraction"),
    Bad("solver-peak-drop-1.5", table("solver", "peak_drop_fraction = 1.5"), "solver.peak_drop_fraction"),
    Bad("solver-fifth-order-2", table("solver", "fifth_order = 2"), "solver.fifth_order"),
    Bad("solver-h-max-0", table("solver", "h_max_s = 0.0"), "solver.h_max_s"),
    Bad("solver-atol-negative", table("solver", "atol_pos = -1e-9"), "solver.atol_pos"),
    Bad("solver-impact-fraction-0", table("solver", "impact_step_fraction = 0.0"), "solver.impact_step_fraction"),
    Bad("grid-solver-rtol", edit(BASE, "rtol = 1e-6", "rtol = 5.0"), "grid[0].solver.rtol"),
    Bad("grid-solver-unknown", table("grid.solver", "x = 1"), "grid[0].solver.x"),
    # -- classification thresholds
    Bad("classify-unknown", table("classify", "foo = 1.0"), "classify.foo"),
    Bad("classify-whirl-negative", table("classify", "whirl_ratio_min = -0.1"), "classify.whirl_ratio_min"),
    Bad("classify-whirl-1.5", table("classify", "whirl_ratio_min = 1.5"), "classify.whirl_ratio_min"),
    Bad("classify-full-rub-1.5", table("classify", "full_rub_fraction = 1.5"), "classify.full_rub_fraction"),
    Bad("classify-full-rub-0", table("classify", "full_rub_fraction = 0.0"), "classify.full_rub_fraction"),
    Bad("classify-full-rub-negative", table("classify", "full_rub_fraction = -0.2"), "classify.full_rub_fraction"),
    Bad("classify-slip-negative", edit(BASE, "rolling_slip_max = 0.1", "rolling_slip_max = -0.1"),
        "classify.rolling_slip_max"),
    Bad("classify-slip-2", edit(BASE, "rolling_slip_max = 0.1", "rolling_slip_max = 2.0"), "classify.rolling_slip_max"),
    Bad("classify-pen-0", table("classify", "pen_flag_fraction = 0.0"), "classify.pen_flag_fraction"),
    Bad("classify-pen-1.5", table("classify", "pen_flag_fraction = 1.5"), "classify.pen_flag_fraction"),
    Bad("classify-pen-negative", table("classify", "pen_flag_fraction = -1.0"), "classify.pen_flag_fraction"),
    Bad("classify-string", edit(BASE, "rolling_slip_max = 0.1", 'rolling_slip_max = "low"'), "classify.rolling_slip_max"),
    Bad("classify-bool-value", table("classify", "whirl_ratio_min = true"), "classify.whirl_ratio_min"),
    Bad("classify-nan", table("classify", "full_rub_fraction = nan"), "classify.full_rub_fraction"),
    # -- initial states
    Bad("initial-rest-redefined", BASE + "[initial.rest]\nradius_mm = 0.5\nwhirl_hz = 1.0\n", "initial.rest"),
    Bad("initial-unknown-key", table("initial.push", "speed = 1.0"), "initial.push.speed"),
    Bad("initial-no-radius", edit(BASE, "radius_mm = 0.5\n", ""), "initial.push"),
    Bad("initial-radius-twice", table("initial.push", "radius_m = 0.0005"), "initial.push"),
    Bad("initial-radius-negative", edit(BASE, "radius_mm = 0.5", "radius_mm = -1.0"), "initial.push.radius_mm"),
    Bad("initial-radius-zero", edit(BASE, "radius_mm = 0.5", "radius_mm = 0.0"), "initial.push.radius_mm"),
    Bad("initial-two-speeds", table("initial.push", "whirl_ratio = 0.5"), "initial.push"),
    Bad("initial-no-speed", edit(BASE, "whirl_hz = 1.0\n", ""), "initial.push"),
    Bad("initial-rolling-string", edit(BASE, "whirl_hz = 1.0", 'rolling = "yes"'), "initial.push.rolling"),
    Bad("initial-whirl-string", edit(BASE, "whirl_hz = 1.0", 'whirl_hz = "fast"'), "initial.push.whirl_hz"),
    Bad("initial-beyond-diverge", edit(BASE, "radius_mm = 0.5", "radius_mm = 60.0"), "initial.push"),
    Bad("initial-name-slash", BASE.replace("[initial.push]", '[initial."a/b"]').replace('"push"]', '"a/b"]'),
        "initial.a/b"),
    Bad("initial-twins", BASE + "[initial.push2]\nradius_mm = 0.5\nwhirl_hz = 1.0\n", "initial.push2"),
    Bad("initial-axis-unknown-name", edit(BASE, '["rest", "push"]', '["rest", "nope"]'), "grid[0].axes.initial"),
    Bad("initial-axis-string", edit(BASE, '["rest", "push"]', '"push"'), "grid[0].axes.initial"),
    Bad("initial-axis-twice", edit(BASE, '["rest", "push"]', '["push", "push"]'), "grid[0].axes.initial"),
    Bad("initial-axis-number", edit(BASE, '["rest", "push"]', "[1]"), "grid[0].axes.initial"),
    Bad("initial-motor-whirl-ratio", edit(edit(edit(BASE, "whirl_hz = 1.0", "whirl_ratio = 0.5"), "speed_hz = [2.29]\n",
        ""), 'drive = "constant_speed"', 'drive = "motor"'), "grid[0].axes.initial"),
    # -- grids and their axes
    Bad("grid-unknown-key", table("grid.axes", "", edit(BASE, 'name = "cs"', 'name = "cs"\nnmae = "x"')), "grid[0].nmae"),
    Bad("grid-name-number", edit(BASE, 'name = "cs"', "name = 3"), "grid[0].name"),
    Bad("grid-name-slash", edit(BASE, 'name = "cs"', 'name = "../cs"'), "grid[0].name"),
    Bad("grid-name-twice", BASE + '[[grid]]\nname = "cs"\n[grid.axes]\nmu = [0.2]\n', "grid[1].name"),
    Bad("grid-drive-unknown", edit(BASE, 'drive = "constant_speed"', 'drive = "turbo"'), "grid[0].drive"),
    Bad("grid-drive-number", edit(BASE, 'drive = "constant_speed"', "drive = 1"), "grid[0].drive"),
    Bad("axis-unknown", grid_axes("mew = [0.1]"), "grid[0].axes.mew"),
    Bad("axis-drive", grid_axes('drive = ["motor"]'), "grid[0].axes.drive"),
    Bad("axis-same-field-twice", grid_axes("R_d_m = [0.05]\nR_d_mm = [50.0]"), "grid[0].axes.R_d_mm"),
    Bad("axis-also-fixed", grid_axes("gap_mm = [0.9, 1.2]"), "grid[0].axes.gap_mm"),
    Bad("axis-ignored-by-drive", grid_axes("torque_scale = [0.5, 1.0]"), "grid[0].axes.torque_scale"),
    Bad("axis-speed-in-motor-grid", edit(no_initial(), 'drive = "constant_speed"', 'drive = "motor"'),
        "grid[0].axes.speed_hz"),
    Bad("axis-empty", edit(BASE, "mu = [0.0, 0.1]", "mu = []"), "grid[0].axes.mu"),
    Bad("axis-string-value", edit(BASE, "mu = [0.0, 0.1]", 'mu = ["a"]'), "grid[0].axes.mu"),
    Bad("axis-nan", edit(BASE, "mu = [0.0, 0.1]", "mu = [nan]"), "grid[0].axes.mu"),
    Bad("axis-inf", edit(BASE, "mu = [0.0, 0.1]", "mu = [inf]"), "grid[0].axes.mu"),
    Bad("axis-nested", edit(BASE, "mu = [0.0, 0.1]", "mu = [[0.1]]"), "grid[0].axes.mu"),
    Bad("axis-bool", edit(BASE, "mu = [0.0, 0.1]", "mu = [true]"), "grid[0].axes.mu"),
    Bad("axis-duplicate-values", edit(BASE, "mu = [0.0, 0.1]", "mu = [0.1, 0.1]"), "grid[0].axes.mu"),
    Bad("axis-int-float-twins", edit(BASE, "mu = [0.0, 0.1]", "mu = [0, 0.0]"), "grid[0].axes.mu"),
    Bad("axis-enum-name-and-code", grid_axes('contact_model = ["consistent", 0]'), "grid[0].axes.contact_model"),
    Bad("axis-enum-unknown-name", grid_axes('contact_model = ["paper", "nope"]'), "grid[0].axes.contact_model"),
    Bad("axis-enum-bad-code", grid_axes("contact_model = [0, 7]"), "grid[0].axes.contact_model"),
    Bad("axis-value-impossible", edit(BASE, "mu = [0.0, 0.1]", "mu = [-1.0, 0.1]"), "grid[0].axes.mu"),
    Bad("axis-huge-int", edit(BASE, "mu = [0.0, 0.1]", "mu = [" + "9" * 400 + "]"), "grid[0].axes.mu"),
    Bad("range-missing-num", edit(BASE, "mu = [0.0, 0.1]", "mu = { start = 0.0, stop = 0.1 }"), "grid[0].axes.mu.num"),
    Bad("range-num-0", edit(BASE, "mu = [0.0, 0.1]", "mu = { start = 0.0, stop = 0.1, num = 0 }"), "grid[0].axes.mu.num"),
    Bad("range-num-float", edit(BASE, "mu = [0.0, 0.1]", "mu = { start = 0.0, stop = 0.1, num = 1.5 }"),
        "grid[0].axes.mu.num"),
    Bad("range-num-1e9-float", edit(BASE, "mu = [0.0, 0.1]", "mu = { start = 0.0, stop = 0.1, num = 1e9 }"),
        "grid[0].axes.mu.num"),
    Bad("range-num-1e9", edit(BASE, "mu = [0.0, 0.1]", "mu = { start = 0.0, stop = 0.1, num = 1000000000 }"),
        "grid[0].axes.mu.num"),
    Bad("range-num-huge", edit(BASE, "mu = [0.0, 0.1]", "mu = { start = 0.0, stop = 0.1, num = " + "9" * 40 + " }"),
        "grid[0].axes.mu.num"),
    Bad("range-start-nan", edit(BASE, "mu = [0.0, 0.1]", "mu = { start = nan, stop = 0.1, num = 3 }"),
        "grid[0].axes.mu.start"),
    Bad("range-stop-string", edit(BASE, "mu = [0.0, 0.1]", 'mu = { start = 0.0, stop = "x", num = 3 }'),
        "grid[0].axes.mu.stop"),
    Bad("range-scale-unknown", edit(BASE, "mu = [0.0, 0.1]", 'mu = { start = 0.0, stop = 0.1, num = 3, scale = "cubic" }'),
        "grid[0].axes.mu.scale"),
    Bad("range-log-from-0", edit(BASE, "mu = [0.0, 0.1]", 'mu = { start = 0.0, stop = 0.1, num = 3, scale = "log" }'),
        "grid[0].axes.mu"),
    Bad("range-empty", edit(BASE, "mu = [0.0, 0.1]", "mu = { start = 0.1, stop = 0.1, num = 3 }"), "grid[0].axes.mu"),
    Bad("range-unknown-key", edit(BASE, "mu = [0.0, 0.1]", "mu = { start = 0.0, stop = 0.1, num = 3, step = 1 }"),
        "grid[0].axes.mu.step"),
    Bad("range-not-distinct", edit(BASE, "mu = [0.0, 0.1]", "mu = { start = 0.1, stop = 0.10000000000000002, num = 5 }"),
        "grid[0].axes.mu"),
    Bad("axis-number", edit(BASE, "mu = [0.0, 0.1]", "mu = 3"), "grid[0].axes.mu"),
    Bad("grid-billion-cases", grid_axes("mu = { start = 0.0, stop = 0.4, num = 1000 }\nk_b = { start = 400.0, stop = 600.0, "
        "num = 1000 }\nk_t = { start = 40.0, stop = 60.0, num = 1000 }").replace("mu = [0.0, 0.1]\n", ""), "grid[0]"),
    Bad("over-max-cases", top("max_cases = 3"), "grid[0]"),
    Bad("grids-over-max-cases", top("max_cases = 5", BASE + '[[grid]]\nname = "cs2"\n[grid.axes]\nmu = [0.2, 0.3]\n'),
        "grid"),
    Bad("axis-speed-zero", edit(BASE, "speed_hz = [2.29]", "speed_hz = [0.0, 2.29]"), "grid[0].axes.speed_hz"),
    Bad("axis-gap-beyond-diverge", grid_axes("diverge_radius_m = [0.0005]"), "grid[0].axes.diverge_radius_m"),
    Bad("duplicate-cases-two-grids", BASE + '[[grid]]\nname = "cs2"\n[grid.fixed]\nC_c = 0.1\n[grid.solver]\nrtol = 1e-6\n'
        '[grid.axes]\nmu = [0.1]\nspeed_hz = [2.29]\n', "two cases are the same", ("sweep",)),
    # -- [boundary]
    Bad("boundary-unknown-key", table("boundary", "step = 2", BOUNDARY), "boundary.step"),
    Bad("boundary-along-drive", edit(BOUNDARY, 'axis = "mu"', 'axis = "drive"'), "boundary.axis"),
    Bad("boundary-along-ignored", edit(BOUNDARY, 'axis = "mu"', 'axis = "torque_scale"'), "boundary.axis"),
    Bad("boundary-along-enum", edit(BOUNDARY, 'axis = "mu"', 'axis = "contact_model"'), "boundary.axis"),
    Bad("boundary-along-ring", edit(BOUNDARY, 'axis = "mu"', 'axis = "ring"'), "boundary.axis"),
    Bad("boundary-unknown-axis", edit(BOUNDARY, 'axis = "mu"', 'axis = "mew"'), "boundary.axis"),
    Bad("boundary-axis-number", edit(BOUNDARY, 'axis = "mu"', "axis = 3"), "boundary.axis"),
    Bad("boundary-axis-on-grid", edit(BOUNDARY, 'axis = "mu"', 'axis = "speed_hz"'), "boundary.axis"),
    Bad("boundary-tolerance-1e-300", edit(BOUNDARY, "tolerance = 0.02", "tolerance = 1e-300"), "boundary.tolerance"),
    Bad("boundary-tolerance-0", edit(BOUNDARY, "tolerance = 0.02", "tolerance = 0.0"), "boundary.tolerance"),
    Bad("boundary-tolerance-wide", edit(BOUNDARY, "tolerance = 0.02", "tolerance = 0.5"), "boundary.tolerance"),
    Bad("boundary-tolerance-missing", edit(BOUNDARY, "tolerance = 0.02\n", ""), "boundary.tolerance"),
    Bad("boundary-start-string", edit(BOUNDARY, "start = 0.0", 'start = "a"'), "boundary.start"),
    Bad("boundary-stop-below-start", edit(BOUNDARY, "stop = 0.3", "stop = -0.3"), "boundary"),
    Bad("boundary-coarse-1", edit(BOUNDARY, "coarse = 4", "coarse = 1"), "boundary.coarse"),
    Bad("boundary-coarse-huge", edit(BOUNDARY, "coarse = 4", "coarse = 1000000"), "boundary.coarse"),
    Bad("boundary-predicate", edit(BOUNDARY, 'predicate = "backward"', 'predicate = "sideways"'), "boundary.predicate"),
    Bad("boundary-negative-mu", edit(BOUNDARY, "start = 0.0", "start = -0.2"), "boundary"),
    Bad("boundary-two-grids", BOUNDARY + '[[grid]]\nname = "cs2"\n[grid.axes]\nspeed_hz = [3.0]\n', "grid"),
    Bad("boundary-table-list", edit(BOUNDARY, "[boundary]\n", "[[boundary]]\n"), "boundary"),
    # -- [hysteresis]
    Bad("hysteresis-strings", edit(HYSTERESIS, "[2.29, 3.0]", '["a", "b"]'), "hysteresis.speed_hz"),
    Bad("hysteresis-missing-speeds", edit(HYSTERESIS, "speed_hz = [2.29, 3.0]", "# none"), "hysteresis.speed_hz"),
    Bad("hysteresis-unknown-key", table("hysteresis", "steps = 3", HYSTERESIS), "hysteresis.steps"),
    Bad("hysteresis-one-speed", edit(HYSTERESIS, "[2.29, 3.0]", "[2.29]"), "hysteresis.speed_hz"),
    Bad("hysteresis-zero-speed", edit(HYSTERESIS, "[2.29, 3.0]", "[0.0, 3.0]"), "hysteresis.speed_hz"),
    Bad("hysteresis-motor", edit(HYSTERESIS, 'drive = "constant_speed"', 'drive = "motor"'), "grid"),
    Bad("hysteresis-speed-on-grid", edit(HYSTERESIS, "mu = [0.02]", "mu = [0.02]\nspeed_hz = [2.0]"), "grid"),
    Bad("hysteresis-and-boundary", HYSTERESIS + "[boundary]\naxis = \"gap_mm\"\nstart = 0.5\nstop = 2.0\ntolerance = 0.1\n",
        "hysteresis"),
    Bad("hysteresis-number-speeds", edit(HYSTERESIS, "[2.29, 3.0]", "3"), "hysteresis.speed_hz"),
    Bad("hysteresis-nan", edit(HYSTERESIS, "[2.29, 3.0]", "[2.29, nan]"), "hysteresis.speed_hz"),
    Bad("hysteresis-settle-stop", edit(HYSTERESIS, "t_end_s = 0.2", "t_end_s = 0.2\nsettle_window_s = 0.05\nsettle_stop = 1"),
        "solver.settle_stop"),
    Bad("hysteresis-huge", edit(HYSTERESIS, "[2.29, 3.0]", "{ start = 1.0, stop = 8.0, num = 100000000 }"),
        "hysteresis.speed_hz"),
    # -- size and kind of the file (issue 20)
    Bad("config-over-a-megabyte", top('description = "' + "x" * 1_100_000 + '"'), "larger than 1,048,576 bytes"),
    Bad("description-too-long", top('description = "' + "d" * 5000 + '"'), "description"),
    Bad("output-too-long", top('output = "' + "a/" * 2500 + '"'), "output"),
    Bad("key-too-long", table("fixed", "k" * 5000 + " = 1.0"), "characters, more than 4,096"),
    Bad("config-fifo", "", "not a regular file", as_fifo=True),
    # -- hysteresis: what a chain cannot carry, refused before anything is written
    Bad("hysteresis-flexible-ring", table("grid.axes", "", HYSTERESIS).replace("[[grid]]", '[fixed]\nring = "flexible"\n'
        "[[grid]]"), "ring"),
    Bad("hysteresis-ring-axis", edit(HYSTERESIS, "mu = [0.02]", 'mu = [0.02]\nring = ["fixed", "flexible"]'),
        "grid[0].axes.ring"),
    # -- [ensemble]: every replica starts as an [initial] state must
    Bad("ensemble-perturb-1e300", ensemble("perturb_mm = 1e300"), "ensemble.perturb_mm", ("sweep",)),
    Bad("ensemble-perturb-100mm", ensemble("perturb_mm = 100.0"), "ensemble.perturb_mm", ("sweep",)),
    Bad("ensemble-perturb-beyond-gap", ensemble("perturb_mm = 5.0"), "ensemble.perturb_mm", ("sweep",)),
    Bad("ensemble-perturb-m-beyond-gap", ensemble("perturb_m = 0.002"), "ensemble.perturb_m", ("sweep",)),
    Bad("ensemble-start-beyond-diverge", ensemble("perturb_mm = 1.0", edit(edit(BASE, "gap_mm = 0.9", "gap_mm = 2.0"),
        "radius_mm = 0.5", "radius_mm = 49.9")), "ensemble.perturb_mm", ("sweep",)),
    Bad("ensemble-perturb-zero", ensemble("perturb_mm = 0.0"), "ensemble.perturb_mm", ("sweep",)),
    # -- a parameter the chosen law, friction or ring never reads
    Bad("axis-K_hc-under-kelvin-voigt", grid_axes("K_hc = [1e6, 1e7]"), "grid[0].axes.K_hc"),
    Bad("axis-C_c-under-hunt-crossley", table("grid.axes", "C_c = [0.1, 0.2]", hunt_crossley(no_initial())),
        "grid[0].axes.C_c"),
    Bad("grid-fixed-C_c-under-hunt-crossley", table("fixed", 'contact_law = "hunt_crossley"'), "grid[0].fixed.C_c"),
    Bad("axis-mu-static-under-coulomb", grid_axes("mu_static = [0.2, 0.3]"), "grid[0].axes.mu_static"),
    Bad("grid-fixed-mu-static-under-coulomb", table("grid.fixed", "mu_static = 0.3"), "grid[0].fixed.mu_static"),
    Bad("axis-v-eps-under-paper", table("fixed", 'contact_model = "paper"', grid_axes("v_eps_m_s = [0.01, 0.001]")),
        "grid[0].axes.v_eps_m_s"),
    Bad("axis-k-s-fixed-ring", grid_axes("k_s = [1e5, 1e6]"), "grid[0].axes.k_s"),
    Bad("fixed-k-s-fixed-ring", table("fixed", "k_s = 1e5"), "fixed.k_s"),
    Bad("axis-mu-ring-none", table("fixed", 'ring = "none"'), "grid[0].axes.mu"),
    Bad("axis-K_hc-beside-kelvin-voigt", grid_axes('contact_law = ["kelvin_voigt", "hunt_crossley"]\nK_hc = [1e6, 1e7]'),
        "grid[0].axes.K_hc"),
    Bad("boundary-along-K_hc-under-kelvin-voigt", edit(BOUNDARY, 'axis = "mu"', 'axis = "K_hc"'), "boundary.axis"),
    Bad("boundary-along-k-s-fixed-ring", edit(BOUNDARY, 'axis = "mu"', 'axis = "k_s"'), "boundary.axis"),
    Bad("boundary-that-never-crosses", edit(edit(edit(edit(BOUNDARY, 'axis = "mu"', 'axis = "gap_mm"'), "start = 0.0",
        "start = 0.5"), "stop = 0.3", "stop = 2.0"), "tolerance = 0.02", "tolerance = 0.1").replace(
        "[[grid]]", '[fixed]\nring = "none"\n[[grid]]'), "boundary"),
    # -- settling that cannot work
    Bad("settle-window-beyond-t-end", table("solver", "settle_window_s = 0.5"), "solver.settle_window_s"),
    Bad("settle-window-too-long-for-three", table("solver", "settle_window_s = 0.1"), "solver.settle_window_s"),
    Bad("settle-tolerance-without-window", table("solver", "settle_tolerance = 0.05"), "solver.settle_tolerance"),
    Bad("grid-settle-tolerance-without-window", table("grid.solver", "settle_tolerance = 0.05"),
        "grid[0].solver.settle_tolerance"),
    # -- values beyond what the model represents
    Bad("fixed-theta0-1e300", table("fixed", "theta0_rad = 1e300"), "fixed.theta0_rad"),
    Bad("fixed-restitution-1e-300", hunt_crossley(table("fixed", "restitution = 1e-300")), "fixed.restitution"),
    Bad("fixed-restitution-below-hunt-crossley", hunt_crossley(table("fixed", "restitution = 0.3")), "fixed.restitution"),
    Bad("fixed-restitution-below-lankarani", hunt_crossley(table("fixed", 'hc_damping = "lankarani_nikravesh"\n'
        "restitution = 0.6")), "fixed.restitution"),
    Bad("fixed-mu-1e308", table("fixed", "mu = 1e308"), "fixed.mu"),
    Bad("axis-mu-above-10", edit(BASE, "mu = [0.0, 0.1]", "mu = [0.0, 11.0]"), "grid[0].axes.mu"),
    Bad("runup-target-beyond-no-load", edit(edit(no_initial(), 'drive = "constant_speed"', 'drive = "motor"'),
        "speed_hz = [2.29]\n", "").replace("[grid.solver]\nrtol = 1e-6", "[grid.solver]\nrtol = 1e-6\nstop_speed_hz = 30.0"),
        "grid[0].solver.stop_speed_hz", ("sweep",)),
    # -- a hold with nothing to hold
    Bad("hold-at-constant-speed", table("grid.solver", "hold_s = 2.0"), "grid[0].solver.hold_s"),
    Bad("hold-without-target", edit(edit(no_initial(), 'drive = "constant_speed"', 'drive = "motor"'),
        "speed_hz = [2.29]\n", "").replace("[grid.solver]\nrtol = 1e-6", "[grid.solver]\nrtol = 1e-6\nhold_s = 2.0"),
        "grid[0].solver.hold_s", ("sweep",)),
    Bad("hold-negative", table("solver", "hold_s = -1.0"), "solver.hold_s"),
    Bad("hold-1e300", table("solver", "hold_s = 1e300"), "solver.hold_s"),
    Bad("boundary-p-backward-on-run-ups", edit(edit(edit(BOUNDARY, 'drive = "constant_speed"', 'drive = "motor"\n'
        '[grid.solver]\nstop_speed_ratio = 1.5'), "speed_hz = [2.29]", "torque_scale = [0.1]"),
        'predicate = "backward"', 'predicate = "p_backward"') + "[ensemble]\nreplicas = 4\nperturb_mm = 0.01\n",
        "boundary.predicate", ("boundary",)),
    # -- a config meant for another command
    Bad("sweep-of-a-boundary-config", BOUNDARY, "rubmap boundary", ("sweep", "hysteresis")),
    Bad("sweep-of-a-hysteresis-config", HYSTERESIS, "rubmap hysteresis", ("sweep", "boundary")),
    Bad("boundary-without-table", no_initial(), "needs a [boundary] table", ("boundary",)),
    Bad("hysteresis-without-table", no_initial(), "needs a [hysteresis] table", ("hysteresis",)),
]
