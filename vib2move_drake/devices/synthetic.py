"""Synthetic camera images of tag36h11 tags on the working plane.

Tags are drawn with OpenCV's AprilTag 36h11 dictionary and mapped by the
exact plane-to-image homography of a pinhole camera (supersampled, then
box-filtered), for the tracker and calibration tests and for trying the
tracker without a camera.  Frames and units as in ``tags``.
"""

from __future__ import annotations

import numpy as np

from vib2move_drake.devices.tags import (CameraModel, TagPlacement,
                                         plane_to_pixels, rot2)

_BITS = 8          # tag36h11: 6 data bits + 1 black border bit per side
_QUIET_BITS = 1    # white border drawn around each tag


def tag_image(tag_id: int, pixels_per_bit: int = 16,
              quiet_bits: int = _QUIET_BITS) -> np.ndarray:
    """The tag (black square with its white quiet zone), uint8, upright:
    image up is the tag frame's +y."""
    import cv2  # optional (hardware extra): imported on use
    dictionary = cv2.aruco.getPredefinedDictionary(
        cv2.aruco.DICT_APRILTAG_36h11)
    marker = cv2.aruco.generateImageMarker(dictionary, int(tag_id),
                                           _BITS * pixels_per_bit,
                                           borderBits=1)
    pad = quiet_bits * pixels_per_bit
    return cv2.copyMakeBorder(marker, pad, pad, pad, pad,
                              cv2.BORDER_CONSTANT, value=255)


def _affine(R2, t) -> np.ndarray:
    A = np.eye(3)
    A[:2, :2] = R2
    A[:2, 2] = t
    return A


def _marker_to_tag(size: float, square_px: int, pad_px: int) -> np.ndarray:
    """Marker image pixel (OpenCV centres) -> tag frame T (m)."""
    scale = size / square_px
    edge = pad_px - 0.5          # the black square's left/top edge, px
    return np.array([[scale, 0.0, -edge * scale - size / 2],
                     [0.0, -scale, edge * scale + size / 2],
                     [0.0, 0.0, 1.0]])


def render_tags(camera: CameraModel, R_CP, p_CP, placements,
                background: int = 150, plate_outlines=(),
                supersample: int = 3, noise_sigma: float = 0.0,
                seed: int = 0) -> np.ndarray:
    """A grayscale uint8 image of tags on the plane.

    ``placements``: (TagPlacement, body pose (x, y, theta) in P, face_z m).
    ``plate_outlines``: ((n, 2) corners in P, face_z) drawn light grey.
    """
    import cv2  # optional (hardware extra): imported on use
    k = int(supersample)
    K_hi = camera.K.copy()
    K_hi[0, 0] *= k
    K_hi[1, 1] *= k
    K_hi[0, 2] = k * camera.cx + (k - 1) / 2
    K_hi[1, 2] = k * camera.cy + (k - 1) / 2
    if len(camera.distortion):
        raise ValueError("render_tags draws an undistorted pinhole image")
    size_hi = (camera.width * k, camera.height * k)
    image = np.full(size_hi[::-1], background, dtype=np.uint8)
    R = np.asarray(R_CP, dtype=float)
    p = np.asarray(p_CP, dtype=float)
    hi = CameraModel(K_hi[0, 0], K_hi[1, 1], K_hi[0, 2], K_hi[1, 2],
                     size_hi[0], size_hi[1])
    for outline, face_z in plate_outlines:
        pts = np.column_stack([outline, np.full(len(outline), face_z)])
        pix = plane_to_pixels(hi, R, p, pts)
        cv2.fillConvexPoly(image, np.round(pix).astype(np.int32), 215)
    for tag, pose, face_z in placements:
        ppb = 16
        marker = tag_image(tag.id, ppb)
        square = _BITS * ppb
        pad = _QUIET_BITS * ppb
        plane = K_hi @ np.column_stack([R[:, 0], R[:, 1],
                                        face_z * R[:, 2] + p])
        H = (plane @ _affine(rot2(pose[2]), pose[:2])
             @ _affine(rot2(tag.theta), [tag.x, tag.y])
             @ _marker_to_tag(tag.size, square, pad))
        cv2.warpPerspective(marker, H, size_hi, dst=image,
                            flags=cv2.INTER_LINEAR,
                            borderMode=cv2.BORDER_TRANSPARENT)
    image = cv2.resize(image, (camera.width, camera.height),
                       interpolation=cv2.INTER_AREA)
    if noise_sigma > 0:
        rng = np.random.default_rng(seed)
        noisy = image + rng.normal(0.0, noise_sigma, image.shape)
        image = np.clip(np.round(noisy), 0, 255).astype(np.uint8)
    return image


def look_at(camera_in_P, target_in_P, up_in_P=(0.0, 1.0, 0.0)):
    """(R_CP, p_CP) of a camera at ``camera_in_P`` looking at
    ``target_in_P`` with image-up along ``up_in_P`` (OpenCV frame C)."""
    eye = np.asarray(camera_in_P, dtype=float)
    z = np.asarray(target_in_P, dtype=float) - eye
    z /= np.linalg.norm(z)
    x = np.cross(-np.asarray(up_in_P, dtype=float), z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    R_PC = np.column_stack([x, y, z])
    R_CP = R_PC.T
    return R_CP, -R_CP @ eye


def tag_placements(layout, pose):
    """[(tag, pose, face_z)] for every tag of a TagLayout at ``pose``."""
    return [(tag, tuple(pose), layout.face_z) for tag in layout.tags]


__all__ = ["tag_image", "render_tags", "look_at", "tag_placements",
           "TagPlacement"]
