"""The methods: one package per built-in method, the one loop (``controller``, ``grid_driver``,
``lammps/``), the contracts (``protocols``), the :class:`~expansion.methods.method.Method` noun
(``method``), the registry of names (``registry``) and the public interface for a method of one's
own (``plugin``).

This ``__init__`` imports nothing: ``from expansion.methods.plugin import grid_method`` loads the
interface, not every built-in method.
"""
