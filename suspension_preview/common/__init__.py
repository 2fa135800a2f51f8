"""The layer every other one stands on: the exceptions and the shared input checks (:mod:`.errors`), the command
line's exit codes, read-only arrays, the progress bar, the deferred SIGINT/SIGTERM handling, the memory a command
needs, and the C helpers compiled on first use (:mod:`.compiled`). Imports nothing else of the package."""
