"""The peer benchmark's mesh readers (bench/real_meshes.py) on tiny hand-made files, and its ray
subsets (bench/peer_runners.py) and its agreement measure (bench/bench_peers.py). No
network, no peers: only numpy and kdcast."""
import os
import struct
import sys

import numpy as np
import pytest

BENCH = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "bench")
sys.path.insert(0, BENCH)
import peer_runners  # noqa: E402
import real_meshes  # noqa: E402

OBJ = """# a quad, a triangle with v/vt/vn corners, a pentagon with v//vn and a negative index
v 0 0 0
v 1 0 0
v 1 1 0
v 0 1 0
vt 0 0
vn 0 0 1
f 1 2 3 4
f 1/1/1 2/1/1 4/1/1
v 2 0 0
f 2//1 5//1 3//1 -2//1 4//1

o ignored
usemtl ignored
s off
"""


def test_obj_reader_fan_triangulates_every_corner_form(tmp_path):
    path = tmp_path / "tiny.obj"
    path.write_text(OBJ)
    v, t = real_meshes.read_obj(str(path))
    assert v.dtype == np.float32 and v.shape == (5, 3)
    assert t.dtype == np.int32
    # quad 1 2 3 4 -> 2 triangles; the triangle; the pentagon (-2 is vertex 4 of 5) -> 3 triangles
    assert t.tolist() == [[0, 1, 2], [0, 2, 3], [0, 1, 3], [1, 4, 2], [1, 2, 3], [1, 3, 3]]


def test_obj_reader_names_the_bad_line(tmp_path):
    path = tmp_path / "bad.obj"
    path.write_text("v 0 0 0\nv 1 0 0\nf 1 2 7\n")
    with pytest.raises(ValueError, match=r"bad.obj:3: face index out of range"):
        real_meshes.read_obj(str(path))


def chunk(chunk_id, body):
    return struct.pack("<HI", chunk_id, 6 + len(body)) + body


def test_3ds_reader_merges_meshes_and_skips_unknown_chunks(tmp_path):
    def trimesh(vertices, faces):
        vs = struct.pack("<H", len(vertices)) + np.asarray(vertices, "<f4").tobytes()
        fs = struct.pack("<H", len(faces)) + np.asarray([f + (7,) for f in faces], "<u2").tobytes()
        return chunk(0x4100, chunk(0x4110, vs) + chunk(0x4120, fs) + chunk(0x4160, b"\0" * 48))

    a = chunk(0x4000, b"a\0" + trimesh([(0, 0, 0), (1, 0, 0), (0, 1, 0)], [(0, 1, 2)]))
    b = chunk(0x4000, b"bee\0" + trimesh([(0, 0, 1), (1, 0, 1), (0, 1, 1), (1, 1, 1)], [(0, 1, 2), (1, 3, 2)]))
    data = chunk(0x4D4D, chunk(0x0002, b"\3\0\0\0") + chunk(0x3D3D, chunk(0xAFFF, b"material") + a + b))
    path = tmp_path / "tiny.3ds"
    path.write_bytes(data)
    v, t = real_meshes.read_3ds(str(path))
    assert v.shape == (7, 3) and v[3].tolist() == [0, 0, 1]
    assert t.tolist() == [[0, 1, 2], [3, 4, 5], [4, 6, 5]]


def test_ray_subset_is_even_and_complete_when_the_budget_allows():
    assert peer_runners.ray_subset(10, None).tolist() == list(range(10))
    assert peer_runners.ray_subset(10, 50).tolist() == list(range(10))
    sub = peer_runners.ray_subset(1000, 100)
    assert len(sub) == 100 and sub[0] == 0 and sub[-1] == 999 and np.all(np.diff(sub) > 0)


def test_agreement_counts_hit_miss_triangle_t_error_and_occlusion_on_common_rays():
    import bench_peers
    reference = {"closest_index": np.arange(4), "triangle": np.array([5, -1, 7, 8]),
                 "t": np.array([1.0, np.inf, 2.0, 3.0]),
                 "occluded_index": np.arange(4), "occluded": np.array([True, False, True, False])}
    result = {"closest_index": np.array([0, 2, 3]), "triangle": np.array([5, 6, -1]),
              "t": np.array([1.5, 2.0, np.inf]),
              "occluded_index": np.array([1, 2]), "occluded": np.array([False, False])}
    a = bench_peers.agreement(result, reference)
    assert a["rays"] == 3
    assert a["hit_miss"] == pytest.approx(2 / 3)      # ray 3: a miss where Embree hit
    assert a["same_triangle"] == 0.5                  # of rays 0 and 2, which both hit
    assert a["t_error_max"] == 0.5 and a["t_error_mean"] == 0.25
    assert a["occluded_same"] == 0.5
