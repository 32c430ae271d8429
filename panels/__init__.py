from . import inbetweens

CLASSES = (*inbetweens.CLASSES,)
