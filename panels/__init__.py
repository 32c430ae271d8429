from . import inbetweens, output, registration, shot

CLASSES = (*inbetweens.CLASSES, *registration.CLASSES, *shot.CLASSES, *output.CLASSES)
