from . import inbetweens, registration

CLASSES = (*inbetweens.CLASSES, *registration.CLASSES)
