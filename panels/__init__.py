from . import inbetweens, registration, shot

CLASSES = (*inbetweens.CLASSES, *registration.CLASSES, *shot.CLASSES)
