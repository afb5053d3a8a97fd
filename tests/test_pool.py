"""Ten live Renderers, Glasses or Simulations of one size compile their kernels once between them
(`runtime.Pool`), and each one's results are what a lone one gives, byte for byte, however they
take turns."""
import statistics
import time

import numpy as np
import pytest
from taichi.lang import kernel_impl

from tifluid import Simulation
from tifluid.geometry import meshes
from tifluid.models.paper import constants as model
from tifluid.render import Camera, Renderer
from tifluid.render.glass import Glass

TEN = 10


@pytest.fixture
def compilations(monkeypatch):
    """How many Taichi kernels have been compiled since the test began (Taichi's own kernels too,
    such as to_numpy's for each field)."""
    count = [0]
    materialize = kernel_impl.Kernel.materialize

    def counting(self, key=None, args=None, arg_features=None):
        if (key or (self.func, 0, self.autodiff_mode)) not in self.compiled_kernels:
            count[0] += 1
        return materialize(self, key, args, arg_features)

    monkeypatch.setattr(kernel_impl.Kernel, "materialize", counting)
    return count


def first_uses(make, use, compilations):
    """Make TEN objects, keeping them all alive, each used once right after it is made: the objects,
    each first use's result and seconds (making included), and the compilations from the second on."""
    objects, results, seconds = [], [], []
    compiled_after_first = 0
    for k in range(TEN):
        before = compilations[0]
        start = time.perf_counter()
        objects.append(make(k))
        results.append(use(objects[-1], k))
        seconds.append(time.perf_counter() - start)
        if k:
            compiled_after_first += compilations[0] - before
    return objects, results, seconds, compiled_after_first


def assert_quick(seconds):
    """The target is 50 ms to each later first use; a shared machine may stall one, so: their median,
    within 50 ms or 5% of the first one (which compiled the kernels)."""
    assert statistics.median(seconds[1:]) <= max(0.05, 0.05 * seconds[0]), seconds


def drops():
    """TEN different drops (meshes of one size, their faces in different orders) seen from TEN cameras."""
    v, f = meshes.icosphere(2)
    rng = np.random.default_rng(3)
    return [(v * (1.0 + 0.3 * rng.random(3)) + 0.02 * rng.normal(size=v.shape), f[rng.permutation(len(f))],
             Camera(azimuth=20.0 * k)) for k in range(TEN)]


def test_ten_live_renderers_compile_once_and_draw_what_a_lone_one_draws(compilations):
    cases = drops()

    def draw(r, k):
        v, f, cam = cases[k]
        return r.render(v, f, camera=cam, colour=(0.2, 0.5 + 0.05 * k, 0.8))

    renderers, images, seconds, compiled = first_uses(lambda k: Renderer(64, 48, ssaa=2), draw, compilations)
    assert compiled == 0
    assert_quick(seconds)
    ids = [r.triangle_ids() for r in renderers]            # each its own last frame, after all ten drew
    for k in reversed(range(TEN)):                         # and again, in another order
        assert draw(renderers[k], k).tobytes() == images[k].tobytes()
        assert np.array_equal(renderers[k].triangle_ids(), ids[k])
    for r in renderers:
        r.close()
    with Renderer(64, 48, ssaa=2) as lone:
        for k in range(TEN):
            assert draw(lone, k).tobytes() == images[k].tobytes()
            assert np.array_equal(lone.triangle_ids(), ids[k])


def test_ten_live_glasses_compile_once_and_trace_what_a_lone_one_traces(compilations):
    cases = drops()
    rays = np.array([[0.0, 0.0, 5.0]] * 3), np.array([[0.0, 0.0, -1.0], [0.1, 0.0, -1.0], [0.0, 1.0, 0.0]])

    def trace(g, k):
        v, f, cam = cases[k]
        return g.render(v, f, camera=cam, tint=(1.0, 1.0 - 0.05 * k, 1.0))

    glasses, images, seconds, compiled = first_uses(lambda k: Glass(24, 20), trace, compilations)
    assert compiled == 0
    assert_quick(seconds)
    ids = [g.triangle_ids() for g in glasses]
    shares = [g.refined_share() for g in glasses]
    hits = [g.first_hits(*rays) for g in glasses]          # each on its own mesh, loaded again
    for k in reversed(range(TEN)):
        assert trace(glasses[k], k).tobytes() == images[k].tobytes()
        assert glasses[k].builds == 1                      # its BVH was loaded again, not rebuilt
    for g in glasses:
        g.close()
    with Glass(24, 20) as lone:
        for k in range(TEN):
            assert trace(lone, k).tobytes() == images[k].tobytes()
            assert np.array_equal(lone.triangle_ids(), ids[k]) and lone.refined_share() == shares[k]
            face, t = lone.first_hits(*rays)
            assert np.array_equal(face, hits[k][0]) and np.array_equal(t, hits[k][1])


def numpy_step(x, edges, kg, ke, maxdisp):
    """The paper's step in float64 numpy (no box): an account kept outside the shared fields."""
    disp = model.repulsion_numpy(x, kg * kg)
    d = x[edges[:, 0]] - x[edges[:, 1]]
    pull = d * (np.linalg.norm(d, axis=1, keepdims=True) / ke)
    np.add.at(disp, edges[:, 0], -pull)
    np.add.at(disp, edges[:, 1], pull)
    length = np.linalg.norm(disp, axis=1, keepdims=True)
    return x + disp / length * np.minimum(length, maxdisp)


@pytest.mark.parametrize("dtype, repulsion", [("f32", "direct"), ("f64", "direct"), ("f64", "barnes-hut")])
def test_ten_live_simulations_compile_once_and_step_as_a_lone_one_does(compilations, dtype, repulsion):
    cases = drops()
    c = model.normalised(*cases[0][:2])

    def make(k):
        v, f, _ = cases[k]
        # pairs with one ke: their springs are the same, each other's turn leaves them in the fields
        return Simulation(v, f, kg=c.kg, ke=c.ke * (1 + 0.1 * (k // 2)), maxdisp=c.maxdisp, dtype=dtype,
                          repulsion=repulsion)

    def run(sim, k, rounds=range(3)):
        """Each round one step, a poke in round 1 (a new ke for odd k, a reset for even ones): the
        same calls whether the simulations take turns round by round or one runs alone."""
        for r in rounds:
            if r == 1:
                if k % 2:
                    sim.set_constants(ke=c.ke * 2)
                else:
                    sim.set_vertices(cases[k][0] * 0.9)
            sim.step()
        return sim.vertices

    sims, _, seconds, compiled = first_uses(make, lambda sim, k: run(sim, k, [0]), compilations)
    assert compiled == 0
    assert_quick(seconds)
    for r in (1, 2):                                       # the rest in turns
        for k in reversed(range(TEN)):
            run(sims[k], k, [r])
    taking_turns = [sim.vertices for sim in sims]
    for sim in sims:
        sim.close()
    for k in range(TEN):
        lone = make(k)
        assert run(lone, k).tobytes() == taking_turns[k].tobytes()
        if (dtype, repulsion) == ("f64", "direct"):     # and right, not only alike: each with its own ke
            v, edges = cases[k][0], lone.edges
            x = 0.9 * v if k % 2 == 0 else numpy_step(v, edges, c.kg, c.ke * (1 + 0.1 * (k // 2)), c.maxdisp)
            for _ in range(2):
                x = numpy_step(x, edges, c.kg, lone.ke, c.maxdisp)
            assert np.abs(taking_turns[k] - x).max() <= 1e-9 * np.abs(x).max()
        lone.close()


def test_outgrowing_the_shared_fields_leaves_the_others_drawing_what_they_drew():
    (small, small_f), (big, big_f) = meshes.icosphere(1), meshes.icosphere(3)   # 80 and 1280 triangles
    for make in (lambda: Renderer(40, 30, max_triangles=100), lambda: Glass(20, 16, max_triangles=100)):
        a, b = make(), make()
        before = b.render(small, small_f)
        hits = b.triangle_ids()
        a.render(big, big_f)                          # replaces the fields both used by bigger ones
        assert np.array_equal(b.triangle_ids(), hits)
        assert b.render(small, small_f).tobytes() == before.tobytes()
        with make() as lone:
            assert lone.render(big, big_f).tobytes() == a.render(big, big_f).tobytes()
        a.close(), b.close()


def test_a_divergence_outlasts_another_simulation_stepping_in_the_fields():
    from tifluid.core.errors import Diverged

    v, f = meshes.icosphere(1)
    bad = Simulation(v, f, kg=1e30, ke=1.0, maxdisp=0.1)
    with pytest.raises(Diverged):
        bad.step()
    bad.set_constants(kg=0.05)                        # a step would go well now, but the divergence stands ...
    good = Simulation(v, f, kg=0.05, ke=2.0, maxdisp=0.05)
    good.step()
    with pytest.raises(Diverged):                     # ... as it would alone, until set_vertices clears it
        bad.step()
    bad.set_vertices(v)
    bad.step()
    bad.close(), good.close()
