from . import chain, interpolate, landmarks, register

CLASSES = (*interpolate.CLASSES, *landmarks.CLASSES, *register.CLASSES, *chain.CLASSES)
