"""The registry of scene rules, keyed by scene class."""

from __future__ import annotations

__all__ = ["register", "registered", "rules_for"]

_RULES: dict = {}


def register(scene_cls):
    """Class decorator: the decorated rules serve scenes of type ``scene_cls``."""

    def deco(rules):
        _RULES[scene_cls] = rules
        return rules

    return deco


def registered() -> tuple:
    """The scene classes that have rules, in registration order."""
    return tuple(_RULES)


def _names(article="a "):
    names = [c.__name__ for c in _RULES]
    return article + (", ".join(names[:-1]) + " or " + names[-1] if len(names) > 1 else names[0])


def rules_for(scene, *, article="a ", by_name=False):
    """The rules of ``scene`` (by its type), or ``ValueError`` naming the known scenes.

    ``by_name=True`` also accepts any object whose class has the name of a
    registered scene class (duck-typed scenes, as the Langevin bridge takes).
    """
    for cls in type(scene).__mro__:
        if cls in _RULES:
            return _RULES[cls]
    if by_name:
        for cls, rules in _RULES.items():
            if cls.__name__ == type(scene).__name__:
                return rules
    raise ValueError(f"scene must be {_names(article)}, got {type(scene).__name__}")
