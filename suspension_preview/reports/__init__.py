"""What a run reports: running statistics over chunks (:mod:`.chunk_statistics`), ISO 2631-1 comfort, the ride
metrics, the design summary, the result files (:mod:`.files`: CSV and JSON), the sealed result set
(:mod:`.result_set`), the recorder a run streams into (:mod:`.recorder`), the figures and the paper's report.
Imports :mod:`..common`, :mod:`..core` and :mod:`..simulation`."""
