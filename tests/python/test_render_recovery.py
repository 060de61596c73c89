"""Renderer robustness (issue 11, items 3, 6, 7): the image-size cap, recovery after a failed render
(a huge framebuffer under a memory limit used to leave "OpenGL error 0x506" on every later call),
and create/destroy without unbounded growth. Each runs in a subprocess: a crash fails the test."""
import subprocess
import sys
import textwrap

import pytest

from energyaction import render

pytestmark = pytest.mark.skipif(render.egl_unavailable_reason() is not None,
                                reason=f"no EGL OpenGL context: {render.egl_unavailable_reason()}")

PRELUDE = textwrap.dedent("""
    import numpy as np
    from energyaction import render

    def camera(width, height):
        k = render.Intrinsics.from_fov(width=width, height=height, fov_y_deg=60.0, near=0.05, far=5.0)
        return render.Camera(intrinsics=k, world_from_camera=render.look_at(eye=[0, 0, 1], target=[0, 0, 0],
                                                                             up=[1, 0, 0]))
    pose = np.eye(4)
    box = render.VisualInstance(type=render.ShapeType.Box, size=[0.3, 0.2, 0.1], world_from_shape=pose,
                                rgba=[0.8, 0.2, 0.1, 1.0], segmentation_id=1)
""")


def run(code, timeout=300):
    r = subprocess.run([sys.executable, "-c", PRELUDE + textwrap.dedent(code)], capture_output=True, text=True,
                       timeout=timeout)
    assert r.returncode == 0, r.stdout[-2000:] + r.stderr[-3000:]
    return r.stdout


def test_image_size_cap_names_camera_and_cap():
    out = run("""
        r = render.Renderer()
        try:
            r.render([box], [camera(64, 64), camera(4097, 64)])
        except ValueError as e:
            print("CAP", e)
        img = r.render([box], [camera(64, 64)])[0]
        print("OK", img.rgb.shape)
    """)
    assert "CAP" in out and "cameras[1]" in out and "4096" in out
    assert "OK (64, 64, 3)" in out


def test_failed_render_does_not_poison_later_renders():
    out = run("""
        import resource
        r = render.Renderer()
        before = r.render([box], [camera(96, 64)])[0]
        # Make the framebuffer allocation fail: cap the address space so that the 176 MB of numpy
        # outputs fit but the 256 MB of renderbuffers (llvmpipe: host memory) do not.
        vm = [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmSize:")][0] * 1024
        soft, hard = resource.getrlimit(resource.RLIMIT_AS)
        resource.setrlimit(resource.RLIMIT_AS, (vm + (220 << 20), hard))
        failed = False
        try:
            r.render([box], [camera(4096, 4096)])        # 256 MB of framebuffer
        except RuntimeError as e:
            failed = True
            print("FAILED", type(e).__name__, str(e)[:200])
        except MemoryError:
            pass
        finally:
            resource.setrlimit(resource.RLIMIT_AS, (soft, hard))
        for _ in range(3):
            after = r.render([box], [camera(96, 64)])[0]
            assert np.array_equal(after.rgb, before.rgb) and np.array_equal(after.depth, before.depth)
        big = r.render([box], [camera(1024, 1024)])[0]   # and larger ones again, once memory is back
        print("RECOVERED", failed, big.rgb.shape)
    """)
    assert "RECOVERED" in out and "(1024, 1024, 3)" in out   # main before the fix: "OpenGL error 0x506"
    if "FAILED RuntimeError" not in out:
        pytest.skip("could not make the GL framebuffer allocation fail on this driver (later renders did work)")


@pytest.mark.slow
def test_renderer_create_destroy_does_not_grow():
    """Mesa leaked ~9 KB per eglInitialize/eglTerminate; the display is now kept for the process."""
    out = run("""
        import gc
        def rss():
            return [int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmRSS:")][0]
        for _ in range(20):                 # warm-up: caches, first display
            render.Renderer().render([box], [camera(32, 32)])
        gc.collect()
        start = rss()
        for _ in range(300):
            render.Renderer().render([box], [camera(32, 32)])
        gc.collect()
        print("GROWTH_KB", rss() - start)
    """, timeout=600)
    growth = int(out.split("GROWTH_KB")[1].split()[0])
    assert growth < 300 * 3, f"{growth} KB over 300 renderer create/destroy cycles"
