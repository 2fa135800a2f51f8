"""A sweep's plan: its cells grouped into tasks of whole design groups, sized for the workers."""

import math

#: Largest task by mode (cells): small enough that an interruption loses little.
MAX_TASK = {"analytic": 64, "montecarlo": 8, "cosim": 1, "margin": 8, "paper": 1}
TASKS_PER_WORKER = 4  # at least this many tasks per worker, for balance


def plan(cells, mode, workers, design_key):
    """Group ``cells`` into tasks of whole design groups, so that a design is solved once.

    ``design_key(cell)`` names the design a cell needs. Small groups are packed together into tasks
    of about ``len(cells) / (TASKS_PER_WORKER * workers)`` cells; a group is split only when it is
    larger than :data:`MAX_TASK` of ``mode`` (so that an interruption loses little), or when there
    are fewer groups than workers (so that every worker has some of it). The last ``workers`` tasks,
    when they are pieces of a split group, are split once more in halves: the workers then finish
    within half a task of each other.
    """
    workers = max(workers, 1)
    size = max(1, min(MAX_TASK[mode], math.ceil(len(cells) / (TASKS_PER_WORKER * workers))))
    groups = {}
    for cell in cells:
        groups.setdefault(design_key(cell), []).append(cell)
    split = MAX_TASK[mode] if len(groups) >= workers else max(1, min(MAX_TASK[mode], math.ceil(len(cells) / workers)))
    tasks, current, pieces = [], [], set()  # pieces: ids of the tasks that hold part of a group
    for group in groups.values():
        if len(group) >= size:
            chunks = [group[i:i + split] for i in range(0, len(group), split)]
            if len(chunks) > 1:
                pieces.update(id(chunk) for chunk in chunks)
            tasks += chunks
            continue
        if len(current) + len(group) > size:
            tasks.append(current)
            current = []
        current = current + group
    if current:
        tasks.append(current)
    if len(tasks) <= workers:
        return tasks
    out = tasks[:-workers]
    for task in tasks[-workers:]:
        half = (len(task) + 1) // 2
        out += [task[:half], task[half:]] if id(task) in pieces and len(task) > 1 else [task]
    return out
