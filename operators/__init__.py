from . import cameras, chain, compositing, export_game, interpolate, landmarks, pick_landmarks, register

CLASSES = (*interpolate.CLASSES, *landmarks.CLASSES, *pick_landmarks.CLASSES, *register.CLASSES, *chain.CLASSES,
           *cameras.CLASSES, *compositing.CLASSES, *export_game.CLASSES)
