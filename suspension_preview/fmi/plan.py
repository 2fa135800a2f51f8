"""The master's exchange, planned once: the FMI calls of a communication point and their order.

The outputs are read in an order derived from the FMUs' declared output dependencies
(:func:`output_order`), so that each value is set into the inputs it feeds before any output that
depends on them is read; a cycle of direct dependencies (an algebraic loop) is an
:class:`~..errors.AlgebraicLoopError` that names the variables. :func:`plan` turns that order into
a fixed list of :class:`FmiCall` (fmi2GetReal/fmi2SetReal on preallocated buffers, made straight
into the FMUs' functions), which the master's Python loop makes and :mod:`.stepper` hands to C.
"""

from ctypes import c_double, c_int, c_size_t, c_uint, c_void_p
from dataclasses import dataclass

from fmpy.fmi1 import FMICallException

from ..common.errors import AlgebraicLoopError


class FmiCall:
    """One fmi2GetReal or fmi2SetReal of an instance on fixed value references and a fixed buffer.

    A set copies its ``sources`` (``(buffer, index)`` of the values read before it) into its buffer
    first. The call goes straight to the FMU's function with arguments converted once, not through
    fmpy's wrapper, which builds the arrays anew on every call; a status above Warning raises
    fmpy's :class:`FMICallException`, as the wrapper does.
    """

    __slots__ = ("function", "name", "arguments", "values", "sources")

    def __init__(self, instance, name, vrs, sources=()):
        self.function, self.name = fmi_function(instance.slave, name), name
        self.values = (c_double * len(vrs))()
        self.arguments = (c_void_p(instance.slave.component), (c_uint * len(vrs))(*vrs), c_size_t(len(vrs)),
                          self.values)
        self.sources = tuple(sources)

    def __call__(self):
        values = self.values
        for j, (buffer, i) in enumerate(self.sources):
            values[j] = buffer[i]
        status = self.function(*self.arguments)
        if status > 1:
            raise call_error(self.name, status)


def fmi_function(slave, name):
    """The FMU's function ``name`` as an object of its own (``dll[name]`` is new: fmpy's prototype is
    untouched), returning an int status; its arguments must be ctypes objects of the right types."""
    function = slave.dll[name]
    function.restype = c_int
    return function


def call_error(name, status):
    """fmpy's :class:`FMICallException` for the FMI function ``name`` that returned ``status``."""
    return FMICallException(function=name, status=status)


def connections_by_name(models):
    """Every output feeding every other instance's input of the same name.

    ``models``: instance name -> fmpy model description. Returns ``[((source, output), (target,
    input)), ...]`` in the order of the instances and of their variables.
    """
    inputs = {name: {v.name for v in md.modelVariables if v.causality == "input"} for name, md in models.items()}
    return [((src, v.name), (dst, v.name)) for src, md in models.items() for v in md.modelVariables
            if v.causality == "output" for dst in models if dst != src and v.name in inputs[dst]]


@dataclass
class Plan:
    """The exchange of one communication point: ``calls`` (:class:`FmiCall`) in order, and ``slots``,
    (instance, variable) -> (buffer, index) of each output's latest value."""

    calls: list
    slots: dict


def plan(instances, connections, log_variables):
    """The :class:`Plan` of the exchange between ``instances`` (name -> :class:`~.instance.FmuInstance`)
    over ``connections`` (``((source, output), (target, input))``), reading ``log_variables`` too.

    Runs of outputs of one instance are grouped into one fmi2GetReal; each instance's inputs are set
    just before it is next read (or, at the end, before it is stepped).
    """
    schedule = []
    for name, out in output_order(instances, connections):
        if instances[name].variables[out].type != "Real":
            continue
        if schedule and schedule[-1][0] == name:
            schedule[-1][1].append(out)
        else:
            schedule.append((name, [out]))
    targets = {}
    for src, (dst, inp) in connections:
        if instances[src[0]].variables[src[1]].type == "Real":
            targets.setdefault(src, []).append((dst, instances[dst].vr(inp)))
    return _compiled(instances, schedule, targets, log_variables)


def output_order(instances, connections):
    """Every (instance, output) in an order where each is read after the inputs it depends on
    (declared ModelStructure; undeclared: every input) are set; :class:`AlgebraicLoopError` for a cycle."""
    depends = {}  # (instance, output) -> inputs it depends on (declared ModelStructure)
    for name, inst in instances.items():
        for unknown in inst.md.outputs:
            inputs = unknown.dependencies
            if inputs is None:  # not declared: depends on every input
                inputs = [v for v in inst.md.modelVariables if v.causality == "input"]
            depends[(name, unknown.variable.name)] = [(name, v.name) for v in inputs]
    source_of = {dst: src for src, dst in connections}
    order, state = [], {}

    def visit(node, path):
        if state.get(node) == "done":
            return
        if state.get(node) == "active":
            loop = path[path.index(node):] + [node]
            raise AlgebraicLoopError("algebraic loop: " + " -> ".join(f"{i}.{v}" for i, v in loop))
        state[node] = "active"
        for inp in depends.get(node, []):
            if inp in source_of:
                visit(source_of[inp], path + [node])
        state[node] = "done"
        order.append(node)

    for node in sorted(depends, key=lambda n: list(instances).index(n[0])):
        visit(node, [])
    return order


def _compiled(instances, schedule, targets, log_variables):
    """The exchange as a fixed list of fmi2GetReal/fmi2SetReal calls on preallocated buffers.

    A value read lands in its call's buffer and is copied from there into the buffers of the sets
    it feeds (``targets``: (instance, output) -> [(instance, value reference)]).
    """
    calls, slots, pending = [], {}, {}
    for name, outs in schedule:
        if name in pending:
            calls.append(FmiCall(instances[name], "fmi2SetReal", *zip(*pending.pop(name))))
        call = FmiCall(instances[name], "fmi2GetReal", [instances[name].vr(o) for o in outs])
        calls.append(call)
        for i, out in enumerate(outs):
            slots[(name, out)] = (call.values, i)
            for dst, vr in targets.get((name, out), ()):
                pending.setdefault(dst, []).append((vr, (call.values, i)))
    for name, sets in pending.items():
        calls.append(FmiCall(instances[name], "fmi2SetReal", *zip(*sets)))
    for key in log_variables:  # logged variables that feed nothing: read them last
        if key not in slots:
            call = FmiCall(instances[key[0]], "fmi2GetReal", [instances[key[0]].vr(key[1])])
            calls.append(call)
            slots[key] = (call.values, 0)
    return Plan(calls, slots)
