"""Draws the extension's panels and UI lists the way Blender would, into a recording layout.

The PyPI bpy module never calls ``Panel.draw``, so a typo in a panel would only show in a real
window. Every call a draw makes is checked against the running Blender's own ``UILayout``
definitions (function and keyword names, argument types, enum values including icons, layout
attributes), every ``prop`` against the data's properties, every ``operator`` against the
registered operators, and operator properties are set on the operator's real property set (a
value Blender would clip fails).
"""

import inspect
import types

import bpy

UILAYOUT = bpy.types.UILayout.bl_rna


class DrawError(AssertionError):
    pass


def _check_value(where, parameter, value):
    kind = parameter.type
    if kind == 'ENUM':
        allowed = {item.identifier for item in parameter.enum_items}
        values = value if parameter.is_enum_flag else {value}
        if not isinstance(values, (set, str)) or not set(values) <= allowed:
            raise DrawError(f"{where}: {parameter.identifier}={value!r} is not one of Blender's values")
    elif kind == 'STRING' and not isinstance(value, str):
        raise DrawError(f"{where}: {parameter.identifier} must be a string, not {value!r}")
    elif kind == 'BOOLEAN' and not isinstance(value, bool):
        raise DrawError(f"{where}: {parameter.identifier} must be True or False, not {value!r}")
    elif kind == 'INT' and (isinstance(value, bool) or not isinstance(value, int)):
        raise DrawError(f"{where}: {parameter.identifier} must be an int, not {value!r}")
    elif kind == 'FLOAT' and not isinstance(value, (int, float)):
        raise DrawError(f"{where}: {parameter.identifier} must be a number, not {value!r}")
    elif kind == 'POINTER' and value is not None and not isinstance(value, bpy.types.bpy_struct):
        raise DrawError(f"{where}: {parameter.identifier} must be Blender data, not {value!r}")


def _check_property(where, data, name):
    if data is None:
        raise DrawError(f"{where}: no data to show '{name}' of")
    if name not in data.bl_rna.properties:
        raise DrawError(f"{where}: {data.bl_rna.identifier} has no property '{name}'")


class OperatorButton:
    """The properties of an operator button: the operator's real property set, refusing clipped values."""

    def __init__(self, idname, properties):
        object.__setattr__(self, "_idname", idname)
        object.__setattr__(self, "_properties", properties)

    def __getattr__(self, name):
        return getattr(self._properties, name)

    def __setattr__(self, name, value):
        if name not in self._properties.bl_rna.properties:
            raise DrawError(f"{self._idname} has no property '{name}'")
        setattr(self._properties, name, value)
        stored = getattr(self._properties, name)
        if isinstance(value, (int, float)) and not isinstance(value, bool) and abs(stored - value) > 1e-6 * max(1, abs(value)):
            raise DrawError(f"{self._idname}.{name} = {value!r} is stored as {stored!r} (outside its range)")


class RecordingLayout:
    """A stand-in for ``UILayout`` that checks every call and keeps what it was asked to show."""

    def __init__(self, recording, context):
        object.__setattr__(self, "_recording", recording)
        object.__setattr__(self, "_context", context)

    def __setattr__(self, name, value):
        prop = UILAYOUT.properties.get(name)
        if prop is None or name == "rna_type":
            raise DrawError(f"UILayout has no attribute '{name}'")
        _check_value(f"layout.{name}", prop, value)

    def __getattr__(self, name):
        function = UILAYOUT.functions.get(name)
        if function is None:
            raise DrawError(f"UILayout has no function '{name}'")
        return lambda *args, **kwargs: self._call(name, function, args, kwargs)

    def _call(self, name, function, args, kwargs):
        inputs = [p for p in function.parameters if not p.is_output]
        if len(args) > len(inputs):
            raise DrawError(f"layout.{name}: {len(args)} positional arguments, it takes {len(inputs)}")
        given = dict(zip((p.identifier for p in inputs), args))
        for key, value in kwargs.items():
            if key in given:
                raise DrawError(f"layout.{name}: '{key}' given twice")
            given[key] = value
        by_name = {p.identifier: p for p in inputs}
        for key, value in given.items():
            if key not in by_name:
                raise DrawError(f"layout.{name}: no keyword '{key}' (it takes {', '.join(by_name)})")
            _check_value(f"layout.{name}", by_name[key], value)
        missing = [p.identifier for p in inputs if p.is_required and p.identifier not in given]
        if missing:
            raise DrawError(f"layout.{name}: missing {', '.join(missing)}")
        self._recording.append((name, given))
        return self._result(name, function, given)

    def _result(self, name, function, given):
        where = f"layout.{name}"
        if name.startswith("prop") and "property" in given:
            _check_property(where, given.get("data"), given["property"])
        if name == "prop_search":
            _check_property(where, given["search_data"], given["search_property"])
        if name == "template_list":
            _check_property(where, given["dataptr"], given["propname"])
            _check_property(where, given["active_dataptr"], given["active_propname"])
            draw_list(given, self._recording, self._context)
        if name.startswith("operator") and "operator" in given:
            idname = given["operator"]
            try:
                getattr(getattr(bpy.ops, idname.split(".")[0]), idname.split(".")[1]).get_rna_type()
            except (KeyError, IndexError, AttributeError):
                raise DrawError(f"{where}: there is no operator '{idname}'") from None
        outputs = [p for p in function.parameters if p.is_output]
        made = []
        for output in outputs:
            kind = output.fixed_type.identifier if output.type == 'POINTER' else None
            if kind == "UILayout":
                made.append(RecordingLayout(self._recording, self._context))
            elif kind == "OperatorProperties":
                properties = bpy.context.window_manager.operator_properties_last(given["operator"])
                made.append(OperatorButton(given["operator"], properties))
            else:
                made.append(None)
        return made[0] if len(made) == 1 else tuple(made) if made else None


class _Drawn:
    """What a panel's or list's methods see as ``self``: the class's attributes and a layout."""

    def __init__(self, cls, layout):
        self._cls, self.layout = cls, layout

    def __getattr__(self, name):
        value = getattr(self._cls, name)
        return types.MethodType(value, self) if inspect.isfunction(value) else value


def draw_list(given, recording, context):
    cls = getattr(bpy.types, given["listtype_name"], None)
    if cls is None or not issubclass(cls, bpy.types.UIList):
        raise DrawError(f"template_list: no UI list '{given['listtype_name']}' is registered")
    items = getattr(given["dataptr"], given["propname"])
    for index, item in enumerate(items):
        layout = RecordingLayout(recording, context)
        cls.draw_item(_Drawn(cls, layout), context, layout, given["dataptr"], item, 0,
                      given["active_dataptr"], given["active_propname"], index)


def draw_panels(panel_classes, context=None):
    """Draws every panel whose poll passes; returns the recorded calls, [(function, arguments)]."""
    context = context or bpy.context
    recording = []
    for cls in panel_classes:
        if not issubclass(cls, bpy.types.Panel):
            continue
        if hasattr(cls, "poll") and not cls.poll(context):
            continue
        for method in ("draw_header", "draw"):
            if hasattr(cls, method):
                layout = RecordingLayout(recording, context)
                getattr(cls, method)(_Drawn(cls, layout), context)
    return recording


def labels(recording):
    return [given.get("text", "") for name, given in recording if name == "label"]

