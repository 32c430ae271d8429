from . import interpolate

CLASSES = (*interpolate.CLASSES,)
