"""The observers: continuous realizations from the derivation (:mod:`.continuous`) and discrete
ones (:mod:`.discrete`)."""

from omr_freq.observers.continuous import Observer, observer_order

__all__ = ["Observer", "observer_order"]
