from . import inbetweens, output, registration, scans, shot

CLASSES = (*scans.CLASSES, *inbetweens.CLASSES, *registration.CLASSES, *shot.CLASSES, *output.CLASSES)
