from . import (align_camera, cameras, chain, cleaning, compositing, export_game, interpolate, landmarks,
               pick_image_points, pick_landmarks, reconstruction, register, texture, turntable_mat)

CLASSES = (*interpolate.CLASSES, *landmarks.CLASSES, *pick_landmarks.CLASSES, *register.CLASSES, *chain.CLASSES,
           *cameras.CLASSES, *align_camera.CLASSES, *pick_image_points.CLASSES, *compositing.CLASSES,
           *export_game.CLASSES, *reconstruction.CLASSES, *cleaning.CLASSES,
           *texture.CLASSES, *turntable_mat.CLASSES)
