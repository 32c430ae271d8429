from . import interpolate, landmarks, register

CLASSES = (*interpolate.CLASSES, *landmarks.CLASSES, *register.CLASSES)
