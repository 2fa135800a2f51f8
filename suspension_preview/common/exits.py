"""The command line's exit codes, shared by every command.

0 done; 1 a run that stopped part-way (its partial results kept, marked incomplete); 2 a user error
(bad parameters, bad scenario or sweep files, an output folder in use), reported in one line before
anything is written; 130 after SIGINT (Ctrl-C) and 143 after SIGTERM (:func:`~.interrupts.exit_code`);
141 when the output pipe was closed (as for SIGPIPE).
"""

EXIT_USAGE = 2
EXIT_INCOMPLETE = 1
EXIT_INTERRUPTED = 130
EXIT_BROKEN_PIPE = 141
