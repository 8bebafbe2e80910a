"""RGB and metric depth of MuJoCo cameras from one render pass, plus intrinsics and poses.

Cameras are returned upright in the OpenCV convention (x right, y down, z forward):
MuJoCo looks down -z with y up, and Meta-World's `corner*` cameras are mounted upside
down, so those are rotated 180 degrees in the image and in `world_from_camera`.
"""

import math

import mujoco
import numpy as np

UPSIDE_DOWN = {"corner", "corner2", "corner3"}
# MuJoCo camera axes -> OpenCV camera axes.
_MJ_TO_CV = np.diag([1.0, -1.0, -1.0])
# A 180 degree turn about the optical axis.
_ROT_180 = np.diag([-1.0, -1.0, 1.0])


def make_fast(model):
    """The fast settings of DESIGN.md: no multisampling (shadows and reflections go per scene)."""
    model.vis.quality.offsamples = 0


class RgbdCamera:
    """Renders one named camera at a fixed resolution; one GL context for all of them."""

    def __init__(self, renderer, model, name):
        self.renderer = renderer
        self.model = model
        self.name = name
        self.cam_id = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_CAMERA, name)
        if self.cam_id < 0:
            names = [model.camera(i).name for i in range(model.ncam)]
            raise ValueError(f"camera `{name}` not in the model; choose one of {names}")
        self.height = renderer.height
        self.width = renderer.width
        self.flip = name in UPSIDE_DOWN
        fovy = float(model.cam_fovy[self.cam_id])
        f = (self.height / 2.0) / math.tan(math.radians(fovy) / 2.0)
        self.intrinsics = (f, f, self.width / 2.0, self.height / 2.0)
        self._rgb = np.empty((self.height, self.width, 3), dtype=np.uint8)
        self._depth = np.empty((self.height, self.width), dtype=np.float32)

    def render(self, data):
        """Returns (rgb uint8 HxWx3, depth_m float32 HxW, world_from_camera 4x4)."""
        r = self.renderer
        r.update_scene(data, camera=self.cam_id)
        scene = r._scene
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = False
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = False
        if r._gl_context:
            r._gl_context.make_current()
        mujoco.mjr_render(r._rect, scene, r._mjr_context)
        mujoco.mjr_readPixels(self._rgb, self._depth, r._rect, r._mjr_context)
        depth_m = self._metric_depth(self._depth)
        rgb = self._rgb
        # OpenGL rows are bottom-up; an upside-down camera also needs a left-right flip.
        if self.flip:
            rgb, depth_m = rgb[:, ::-1], depth_m[:, ::-1]
        else:
            rgb, depth_m = rgb[::-1], depth_m[::-1]
        rotation = data.cam_xmat[self.cam_id].reshape(3, 3) @ _MJ_TO_CV
        if self.flip:
            rotation = rotation @ _ROT_180
        pose = np.eye(4)
        pose[:3, :3] = rotation
        pose[:3, 3] = data.cam_xpos[self.cam_id]
        return np.ascontiguousarray(rgb), np.ascontiguousarray(depth_m), pose

    def _metric_depth(self, buffer):
        # Undo the reverse-Z OpenGL projection, as mujoco.Renderer does for depth.
        extent = self.model.stat.extent
        near = np.float32(self.model.vis.map.znear * extent)
        far = np.float32(self.model.vis.map.zfar * extent)
        c = -(far + near) / (far - near)
        d = -(np.float32(2) * far * near) / (far - near)
        c = np.float32(-0.5) * c - np.float32(0.5)
        d = np.float32(-0.5) * d
        depth = (d / (buffer.astype(np.float64) + c)).astype(np.float32)
        # Background beyond 10 m is not a measurement: mark it invalid (0).
        depth[(depth > 10.0) | ~np.isfinite(depth)] = 0.0
        return depth
