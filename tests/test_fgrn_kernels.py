"""The Warp kernels against the conformance vectors and the NumPy reference, and their
parameters against the convention of fgrn_warp.fgrn.kernels (model, data in, data out)."""

import ast
from pathlib import Path

import numpy as np
import pytest
import warp as wp
from conftest import cuda_devices, data_json
from fgrn_cases import ALL_BLACK, edge_genomes, wild_genome

from fgrn_warp.fgrn import genome as G
from fgrn_warp.fgrn import kernels as K
from fgrn_warp.fgrn import types as T
from fgrn_warp.fgrn.options import FIRST_RULES, FgrnOptions
from fgrn_warp.fgrn.reference import ReferenceCell, neighbour_inputs, rasterise, robot_ticks
from fgrn_warp.fgrn.trace import trace_cells, trace_reference


def _windows(genomes):
    return [
        (k, l, which, w)
        for k, g in enumerate(genomes)
        for l in range(len(g))
        for which, w in ((0, g.promoter[l]), (1, g.coding[l]))
    ]


def test_reference_rasters_match_vectors():
    vectors = data_json("fgrn/rasters.json")
    for v in vectors:
        assert rasterise(v["window"]).tolist() == v["pixels"], v["window"]
    black = [int((rasterise(w) == 0).sum()) for w in G.PRE_EVOLVED_WINDOWS]
    assert black == [131, 79, 151, 86, 115, 65, 154, 144, 111, 78]


@pytest.mark.parametrize("device", ["cpu"] + cuda_devices())
def test_kernel_rasters_match_vectors(device):
    vectors = data_json("fgrn/rasters.json")
    genome = G.Genome(
        [0] * len(vectors),
        [v["window"] for v in vectors],
        [v["window"] for v in vectors][::-1],
        np.zeros(len(vectors)),
        np.zeros(len(vectors)),
    )
    rasters = K.put_genomes([genome], device=device).rasters.numpy()
    for l, v in enumerate(vectors):
        assert rasters[0, l, 0].tolist() == v["pixels"]
        assert rasters[0, len(vectors) - 1 - l, 1].tolist() == v["pixels"]


def _trace_inputs(traces):
    # 9-input vectors leave the 10th environmental gene at 200, i.e. an input of 1.
    inputs = np.ones((len(traces), max(len(t["inputs"]) for t in traces)))
    for k, t in enumerate(traces):
        inputs[k, : len(t["inputs"])] = t["inputs"]
    return inputs


def _assert_trace(got, expect, atol):
    for k, (g, e) in enumerate(zip(got, expect)):
        assert g["command"] == e["command"], f"tick {k + 1}"
        assert g["output"] == pytest.approx(e["output"], abs=atol), f"tick {k + 1}"
        np.testing.assert_allclose(g["regulatory"], e["regulatory"], atol=atol, err_msg=f"tick {k + 1}")


def _vector_cases():
    """(options, case) of every trace vector: traces.json under the first rules, given
    explicitly; traces_options.json each under its own options."""
    cases = [(FIRST_RULES, t) for t in data_json("fgrn/traces.json")]
    cases += [(FgrnOptions(**t["options"]), t) for t in data_json("fgrn/traces_options.json")]
    return cases


def test_trace_vectors_cover_both_options():
    options = {o for o, _ in _vector_cases()}
    assert FIRST_RULES in options
    assert {o.behavioural_ct_check for o in options} == {True, False}
    assert len({o.command_threshold for o in options}) >= 3
    assert len(data_json("fgrn/traces_options.json")) == 16


def test_reference_matches_trace_vectors():
    for options, t in _vector_cases():
        got = trace_reference(G.Genome.from_dict(t["genome"]), t["inputs"], len(t["expect"]), options)
        _assert_trace(got, t["expect"], atol=1e-9)


def test_option_vectors_differ_from_the_first_rules():
    # Most option cases give a different trace under the first rules: the options matter.
    differ = 0
    for t in data_json("fgrn/traces_options.json"):
        genome = G.Genome.from_dict(t["genome"])
        first = trace_reference(genome, t["inputs"], len(t["expect"]), FIRST_RULES)
        differ += any(
            a["command"] != e["command"] or abs(a["output"] - e["output"]) > 1e-9 for a, e in zip(first, t["expect"])
        )
    assert differ >= 8


@pytest.mark.parametrize("per_block", [False, True])
@pytest.mark.parametrize("device", ["cpu"] + cuda_devices())
def test_kernels_match_trace_vectors(warp_cpu, device, per_block):
    by_options: dict = {}
    for options, t in _vector_cases():
        by_options.setdefault(options, []).append(t)
    for options, traces in by_options.items():
        genomes = [G.Genome.from_dict(t["genome"]) for t in traces]
        got = trace_cells(genomes, _trace_inputs(traces), 33, device, options, per_block=per_block)
        for g, t in zip(got, traces):
            _assert_trace(g, t["expect"], atol=1e-9)  # float64 state: far inside the 1e-3 the spec allows


def _random_batch(seed, n_genomes, n_cells, ticks_inputs=10):
    rng = np.random.default_rng(seed)
    genomes = edge_genomes(rng)
    lengths = rng.integers(1, 48, n_genomes - len(genomes))
    genomes += [
        wild_genome(rng, int(n)) if k % 2 else G.random_genome(rng, int(rng.integers(0, 12)))
        for k, n in enumerate(lengths)
    ]
    owner = np.concatenate([np.arange(n_genomes), rng.integers(0, n_genomes, n_cells - n_genomes)])
    inputs = rng.choice([0.0, 1.0, 0.5, rng.uniform()], size=(n_cells, ticks_inputs))
    inputs[rng.random(n_cells) < 0.1] = 0.0  # no environmental protein present at all
    return genomes, owner, inputs


def _compare(device, seed, n_genomes, n_cells, ticks, raster_checks=1500, per_block=None, options=None):
    genomes, owner, inputs = _random_batch(seed, n_genomes, n_cells)
    batch = K.put_genomes(genomes, device=device, options=options)
    rasters = batch.rasters.numpy()
    windows = _windows(genomes)
    # The reference rasteriser is slow in Python: check a sample of the windows with it,
    # then let the reference cells use those (checked) kernel rasters.
    for n in np.random.default_rng(seed).choice(len(windows), min(raster_checks, len(windows)), replace=False):
        k, l, which, w = windows[n]
        assert np.array_equal(rasters[k, l, which], rasterise(w)), (k, l, which)
    cells = T.CellState.create(batch, owner)
    refs = [
        ReferenceCell(
            genomes[g], rasters=(rasters[g, : len(genomes[g]), 0], rasters[g, : len(genomes[g]), 1]), options=options
        )
        for g in owner
    ]
    cell_inputs = wp.array(inputs, dtype=wp.float64, device=device)
    commands_seen = set()
    for t in range(ticks):
        K.tick(batch, cells, cell_inputs, per_block=per_block)
        outputs, commands, conc = cells.output.numpy(), cells.command.numpy(), cells.regulatory(batch)
        for c, ref in enumerate(refs):
            o, cmd = ref.tick(inputs[c])
            assert commands[c] == cmd, (c, t)
            assert outputs[c] == pytest.approx(o, abs=1e-9), (c, t)
            np.testing.assert_allclose(conc[c], ref.regulatory(), atol=1e-9, err_msg=f"cell {c} tick {t}")
            commands_seen.add(cmd)
    assert commands_seen == {-1, 0, 1}  # the cases exercise every command


@pytest.mark.parametrize("options", [FgrnOptions(), FIRST_RULES, FgrnOptions(False, 0.0)], ids=str)
def test_kernels_match_reference_on_1000_random_genomes(warp_cpu, options):
    _compare("cpu", seed=20261213, n_genomes=1000, n_cells=1200, ticks=5, options=options)


@pytest.mark.parametrize("options", [FgrnOptions(), FIRST_RULES], ids=str)
def test_per_block_layout_matches_reference_on_cpu(warp_cpu, options):
    # The GPU's layout (a block per cell), run on the CPU so CI checks it too.
    _compare("cpu", seed=7, n_genomes=200, n_cells=260, ticks=4, per_block=True, options=options)


def _history(genomes, owner, inputs, ticks=6, device="cpu", options=None, **layout):
    batch = K.put_genomes(genomes, device=device, options=options)
    cells = T.CellState.create(batch, owner)
    x = wp.array(inputs, dtype=wp.float64, device=device)
    history = []
    for _ in range(ticks):
        K.tick(batch, cells, x, **layout)
        history.append(
            (
                cells.output.numpy().copy(),
                cells.conc.numpy().copy(),
                cells.behaviour.numpy().copy(),
                cells.command.numpy().copy(),
            )
        )
    return history


def _assert_same_bits(runs):
    for a, b in zip(*runs):
        for x, y in zip(a, b):
            assert np.array_equal(x, y)


@pytest.mark.parametrize("options", [FgrnOptions(), FIRST_RULES, FgrnOptions(False, 0.0)], ids=str)
def test_both_layouts_agree_bit_for_bit(warp_cpu, options):
    # The per-thread (CPU) and per-block (CUDA) layouts sum exactly (integers and
    # multiples of QUANTUM), so their order does not matter.
    genomes, owner, inputs = _random_batch(3, 120, 300)
    _assert_same_bits(
        [_history(genomes, owner, inputs, options=options, per_block=per_block) for per_block in (False, True)]
    )


def test_options_per_genome_equal_each_genome_alone(warp_cpu):
    # One batch can hold genomes of several experiments, each under its own rules.
    genomes, owner, inputs = _random_batch(4, 60, 90)
    rules = [FgrnOptions(), FIRST_RULES, FgrnOptions(False, 0.0)]
    mixed = [rules[k % 3] for k in range(len(genomes))]
    together = _history(genomes, owner, inputs, options=mixed)
    for r in rules:
        alone = _history(genomes, owner, inputs, options=r)
        cells = np.array([mixed[g] == r for g in owner])
        for (o, c, b, u), (o1, c1, b1, u1) in zip(together, alone):
            for x, y in ((o, o1), (c, c1), (b, b1), (u, u1)):
                assert np.array_equal(x[cells], y[cells])
    with pytest.raises(ValueError, match="needs as many options"):
        K.put_genomes(genomes, device="cpu", options=rules)


def test_options_change_the_commands(warp_cpu):
    # The gate and θ reach the kernels: over random genomes the three rule sets give
    # different commands, and θ = 0 stops only where the output is exactly 0.
    genomes, owner, inputs = _random_batch(3, 120, 300)
    last = {
        o: _history(genomes, owner, inputs, options=o)[-1]
        for o in (FgrnOptions(False, 1 / 3), FIRST_RULES, FgrnOptions(False, 0.0))
    }
    commands = [h[3] for h in last.values()]
    assert not np.array_equal(commands[0], commands[1]) and not np.array_equal(commands[0], commands[2])
    output, command = last[FgrnOptions(False, 0.0)][0], commands[2]
    assert np.array_equal(command == 0, output == 0.0)
    assert np.array_equal(command, np.sign(output).astype(np.int32))


@pytest.mark.parametrize("block_dim", [7, 64, 256])
def test_block_layout_with_many_threads_per_cell_agrees_bit_for_bit(warp_cpu, monkeypatch, block_dim):
    # Warp's CPU blocks (fibers) run block_dim threads per cell as CUDA does, so the
    # block reduction is checked without a GPU: pixels split over 7 threads (uneven),
    # 64 (several per thread) and 256 (one each, some threads without a pixel).
    monkeypatch.setattr(wp.config, "enable_cpu_blocks", True)
    genomes, owner, inputs = _random_batch(5, 40, 60)
    _assert_same_bits(
        [
            _history(genomes, owner, inputs, ticks=4, per_block=False),
            _history(genomes, owner, inputs, ticks=4, per_block=True, block_dim=block_dim),
        ]
    )


def test_genome_too_long_for_the_merge_keys_is_an_error(warp_cpu):
    with pytest.raises(ValueError, match="at most 32767 genes"):
        K.put_genomes([G.random_genome(np.random.default_rng(0))], device="cpu", max_genes=40000)


def test_a_batch_loaded_in_place_equals_a_new_one(warp_cpu):
    """`load_genomes` refills a batch's arrays (a longer genome's rasters leave no trace in the
    slots of a shorter one) and gives what `put_genomes` gives; it refuses a batch of
    another size or a genome longer than its slots."""
    rng = np.random.default_rng(3)
    counts = G.composition(9)
    more = {**counts, G.GeneType.REGULATORY: counts[G.GeneType.REGULATORY] + 6}
    long_ones = [G.random_genome(rng, 9, more) for _ in range(4)]
    short_ones = [G.random_genome(rng, 9) for _ in range(4)]
    slots = len(long_ones[0])
    rules = [FgrnOptions(command_threshold=t) for t in (0.0, 0.1, 0.2, 1 / 3)]
    batch = K.put_genomes(long_ones, device="cpu")
    arrays = [a.ptr for a in batch.arrays()]
    K.load_genomes(batch, short_ones, rules)
    fresh = K.put_genomes(short_ones, device="cpu", max_genes=slots, options=rules)
    for got, want in zip(batch.arrays(), fresh.arrays()):
        assert np.array_equal(got.numpy(), want.numpy())
    assert [a.ptr for a in batch.arrays()] == arrays  # the same arrays: captured work sees the new genomes
    with pytest.raises(ValueError, match="of 4 genomes cannot load 3"):
        K.load_genomes(batch, short_ones[:3])
    small = K.put_genomes(short_ones, device="cpu")
    with pytest.raises(ValueError, match=f"of {len(short_ones[0])} gene slots cannot load a genome of {slots} genes"):
        K.load_genomes(small, long_ones)


@pytest.mark.parametrize("options", [FgrnOptions(), FIRST_RULES], ids=str)
@pytest.mark.parametrize("device", cuda_devices())
def test_cuda_matches_reference(device, options):
    _compare(device, seed=99, n_genomes=300, n_cells=400, ticks=5, options=options)


@pytest.mark.parametrize("device", cuda_devices())
def test_cuda_is_deterministic_at_any_block_size_and_agrees_with_the_cpu(device):
    # On CUDA, run after run and at any block size the same bits (exact sums, no
    # atomics); against the CPU the same commands and concentrations to 1e-9 (CUDA's
    # tanh and fused multiply-adds may round differently from the CPU's).
    genomes, owner, inputs = _random_batch(11, 150, 400)
    cuda = _history(genomes, owner, inputs, device=device)
    _assert_same_bits([cuda, _history(genomes, owner, inputs, device=device)])
    for block_dim in (64, 128, 256):
        _assert_same_bits([cuda, _history(genomes, owner, inputs, device=device, block_dim=block_dim)])
    for (o_gpu, c_gpu, b_gpu, u_gpu), (o_cpu, c_cpu, b_cpu, u_cpu) in zip(cuda, _history(genomes, owner, inputs)):
        assert np.array_equal(u_gpu, u_cpu)
        np.testing.assert_allclose(o_gpu, o_cpu, atol=1e-9)
        np.testing.assert_allclose(c_gpu, c_cpu, atol=1e-9)
        np.testing.assert_allclose(b_gpu, b_cpu, atol=1e-9)


@pytest.mark.parametrize(
    "affinity, options, expected",
    [
        (-5.0, FgrnOptions(False, 0.0), (100.0, 1)),  # binds: D = 0 < −AT; o = −(C̄ − CT) = 100
        (5.0, FgrnOptions(False, 0.0), (0.0, 0)),  # AT > 0: D = 0 is not below −AT, no binding
        (-5.0, FIRST_RULES, (0.0, 0)),  # binds, but the gate C̄ ≥ CT (0 ≥ 100) keeps it silent
    ],
)
def test_all_black_promoter_binds_only_below_a_negative_affinity_threshold(warp_cpu, affinity, options, expected):
    # An all-black promoter against the empty set M: distance D = 0 and C̄ = 0, so the
    # behavioural gene binds exactly when AT < 0; CT = 100 makes its output visible.
    g = G.Genome(
        [G.BEHAVIOURAL, G.RECEPTOR, G.ENVIRONMENTAL],
        [ALL_BLACK, ALL_BLACK, ALL_BLACK],
        [G.PRE_EVOLVED_WINDOWS[1], G.PRE_EVOLVED_WINDOWS[1], G.PRE_EVOLVED_WINDOWS[1]],
        [affinity, 0.0, 0.0],
        [100.0, 0.0, 0.0],
    )
    kernels = trace_cells([g], [[1.0]], 2, "cpu", options=options)[0]
    reference = trace_reference(g, [1.0], 2, options=options)
    for got in (kernels, reference):
        assert [(t["output"], t["command"]) for t in got] == [expected, expected]


def test_cell_state_reset_restarts_from_birth(warp_cpu):
    genomes, owner, inputs = _random_batch(5, 40, 60)
    batch = K.put_genomes(genomes, device="cpu")
    cells = T.CellState.create(batch, owner)
    x = wp.array(inputs, dtype=wp.float64, device="cpu")
    fresh = T.CellState.create(batch, owner)  # a cell at birth, never ticked
    born = (fresh.output.numpy().copy(), fresh.conc.numpy().copy())
    for _ in range(4):
        K.tick(batch, fresh, x)
    expected = (fresh.output.numpy().copy(), fresh.conc.numpy().copy())
    for _ in range(3):
        K.tick(batch, cells, x)  # some history to forget
    cells.reset()
    assert np.array_equal(cells.output.numpy(), born[0]) and np.array_equal(cells.conc.numpy(), born[1])
    for _ in range(4):
        K.tick(batch, cells, x)
    assert np.array_equal(cells.output.numpy(), expected[0]) and np.array_equal(cells.conc.numpy(), expected[1])
    assert not np.array_equal(expected[1], born[1])  # the ticks moved the state: the check can fail


def test_bad_cell_owner_is_rejected(warp_cpu):
    batch = K.put_genomes([G.random_genome(np.random.default_rng(0))], device="cpu")
    with pytest.raises(ValueError, match="cell_genome"):
        T.CellState.create(batch, [0, 1])


def test_bytes_per_cell_tick_counts_shared_tables_once_per_genome(warp_cpu):
    batch = K.put_genomes([G.random_genome(np.random.default_rng(1))], device="cpu")
    from conftest import tool

    bytes_per_cell_tick = tool("episode_hooks", "benchmarks").bytes_per_cell_tick

    alone, shared = bytes_per_cell_tick(batch, 9, 1.0), bytes_per_cell_tick(batch, 9, 8.0)
    assert alone["upper_bound"] == shared["upper_bound"] > alone["compulsory"] > shared["compulsory"]
    # At least the cell's own cytoplasm (int32 value + float64 concentration per pixel),
    # written and read once, and its gene state.
    assert shared["compulsory"] > 225 * 12 * 2 + batch.max_genes * 8 * 6


# ---- the kernels' parameters (fgrn_warp.fgrn.kernels, module docstring) ----------------------


def _is_warp(node: ast.FunctionDef, kind: str) -> bool:
    return any(ast.unparse(d) == f"wp.{kind}" for d in node.decorator_list)


def _rank(name: str) -> int:
    """The group of a parameter by its name: model 0, data in 1, data out 2."""
    return 2 if name.endswith("_out") else 1 if name.endswith("_in") else 0


def kernel_parameter_faults(source: str) -> list[str]:
    """Where a Warp kernel or function of `source` breaks the parameter convention:
    it writes a parameter that is not `_out` (a model or `_in` one), passes one as a
    function's `_out` argument, or lists its array parameters out of the order model,
    data in, data out."""
    tree = ast.parse(source)
    warp = {
        n.name: n
        for n in tree.body
        if isinstance(n, ast.FunctionDef) and (_is_warp(n, "kernel") or _is_warp(n, "func"))
    }
    faults = []
    for name, node in warp.items():
        params = [a.arg for a in node.args.args]
        arrays = [a.arg for a in node.args.args if a.annotation is not None and "wp.array" in ast.unparse(a.annotation)]
        ranks = [_rank(p) for p in arrays]
        if ranks != sorted(ranks):
            faults.append(f"{name}: parameters out of order (model, data in, data out): {arrays}")
        for inner in ast.walk(node):
            targets = inner.targets if isinstance(inner, ast.Assign) else [getattr(inner, "target", None)]
            for target in targets:
                base = target
                while isinstance(base, (ast.Subscript, ast.Attribute)):
                    base = base.value
                if base is not target and isinstance(base, ast.Name) and base.id in params and _rank(base.id) != 2:
                    faults.append(f"{name}: writes {base.id}")
            if isinstance(inner, ast.Call) and isinstance(inner.func, ast.Name) and inner.func.id in warp:
                callee = [a.arg for a in warp[inner.func.id].args.args]
                for arg, slot in zip(inner.args, callee):
                    if isinstance(arg, ast.Name) and arg.id in params and _rank(slot) == 2 and _rank(arg.id) != 2:
                        faults.append(f"{name}: passes {arg.id} as {inner.func.id}'s {slot}")
    return faults


def test_no_kernel_writes_what_it_only_reads():
    assert kernel_parameter_faults(Path(K.__file__).read_text()) == []


def test_the_parameter_check_sees_a_write_to_an_input():
    bad = """
@wp.func
def _set(c: int, x_out: wp.array(dtype=float)):
    x_out[c] = 1.0

@wp.kernel
def _k(gene_type: wp.array(dtype=int), conc_in: wp.array(dtype=float), conc_out: wp.array(dtype=float)):
    c = wp.tid()
    conc_in[c] = 0.0
    gene_type[c] += 1
    _set(c, conc_in)

@wp.kernel
def _late(conc_out: wp.array(dtype=float), conc_in: wp.array(dtype=float)):
    conc_out[0] = conc_in[0]
"""
    assert kernel_parameter_faults(bad) == [
        "_k: writes conc_in",
        "_k: writes gene_type",
        "_k: passes conc_in as _set's x_out",
        "_late: parameters out of order (model, data in, data out): ['conc_out', 'conc_in']",
    ]


# ---- cells that sense and talk (docs/model.md §6) ----------------------------------------


def _snake_table():
    from fgrn_warp.robot.morphology import analyse, load_robot, neighbour_table

    return neighbour_table(analyse(load_robot("snake7")))


def test_the_neighbour_inputs_are_the_references_bit_for_bit(warp_cpu):
    rng = np.random.default_rng(36)
    table, robots = _snake_table(), 6
    modules = table.shape[0]
    outputs = rng.uniform(-200.0, 200.0, robots * modules)
    outputs[::5], outputs[1], outputs[2] = 0.0, 200.0, -200.0
    silent = rng.random((robots, modules)) < 0.3
    batch = K.put_genomes([G.random_genome(rng, 9)])
    cells = T.CellState.create(batch, np.zeros(robots * modules, np.int32))
    cells.output.assign(outputs)
    inputs = wp.array(np.full((robots * modules, 20), -1.0), dtype=wp.float64)
    K.neighbour_inputs(cells, wp.array(table, dtype=wp.int32), wp.array(silent.astype(np.int32)), 12, inputs)
    got = inputs.numpy().reshape(robots, modules, 20)
    assert (got[..., :12] == -1.0).all()  # the other inputs are left alone
    for r in range(robots):
        want = neighbour_inputs(outputs[r * modules : (r + 1) * modules], table, silent[r])
        assert got[r, :, 12:].tobytes() == want.tobytes(), r
    assert (got[..., 12:][..., table < 0] == 0).all() and set(np.unique(want)) > {0.0}


def test_cells_that_talk_tick_as_the_reference_robot(warp_cpu):
    """Robots of the snake's shape whose cells hear their neighbours' outputs every tick:
    the kernels (neighbour inputs, then the tick) against `reference.robot_ticks`, each
    robot its own genome with some modules silent."""
    rng = np.random.default_rng(3636)
    table, ticks = _snake_table(), 10
    modules = table.shape[0]
    genomes = [G.random_genome(rng, 17) for _ in range(24)]
    static = rng.choice([0.0, 1.0, 0.5], size=(modules, 9))
    silent = rng.random((len(genomes), modules)) < 0.15
    batch = K.put_genomes(genomes)
    cells = T.CellState.create(batch, np.repeat(np.arange(len(genomes)), modules))
    inputs = wp.array(np.tile(np.concatenate([static, np.zeros((modules, 8))], axis=1), (len(genomes), 1)))
    neighbour, quiet = wp.array(table, dtype=wp.int32), wp.array(silent.astype(np.int32))
    history = []
    for _ in range(ticks):
        K.neighbour_inputs(cells, neighbour, quiet, 9, inputs)
        K.tick(batch, cells, inputs)
        history.append(
            (cells.output.numpy().reshape(-1, modules).copy(), cells.command.numpy().reshape(-1, modules).copy())
        )
    talked = 0
    for r, genome in enumerate(genomes):
        reference = robot_ticks(genome, static, table, ticks, silent=silent[r])
        for t, (outputs, commands) in enumerate(reference):
            assert history[t][1][r].tolist() == commands.tolist(), (r, t)
            np.testing.assert_allclose(history[t][0][r], outputs, atol=1e-9, err_msg=f"robot {r} tick {t}")
        alone = robot_ticks(genome, static, np.full_like(table, -1), ticks)
        talked += any(not np.array_equal(a[1], b[1]) for a, b in zip(alone, reference))
    assert talked >= 1  # hearing the neighbours changes what some robots do


def test_inputs_that_change_every_tick_tick_as_the_reference(warp_cpu):
    """The tilt sensors rewrite the inputs before every tick: new random inputs each tick."""
    rng = np.random.default_rng(12)
    genomes = [G.random_genome(rng, 12) for _ in range(60)]
    batch = K.put_genomes(genomes)
    cells = T.CellState.create(batch, np.arange(len(genomes)))
    refs = [ReferenceCell(g) for g in genomes]
    inputs = wp.zeros((len(genomes), 12), dtype=wp.float64)
    for t in range(10):
        x = np.concatenate([np.ones((len(genomes), 1)), rng.choice([0.0, 1.0], (len(genomes), 8))], axis=1)
        x = np.concatenate([x, rng.uniform(0.0, 1.0, (len(genomes), 3))], axis=1)
        inputs.assign(x)
        K.tick(batch, cells, inputs)
        for c, ref in enumerate(refs):
            output, command = ref.tick(x[c])
            assert cells.command.numpy()[c] == command, (c, t)
            assert cells.output.numpy()[c] == pytest.approx(output, abs=1e-9), (c, t)
