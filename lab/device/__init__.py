"""The lab's device wiring: an experiment's twin (``twin_of``), its controller stack on a device,
the run's files in ``simulate``'s format (``logs``) and the experiment ``simulate`` runs with a
device run's sensing and delay (``simulated``). The hardware layer is ``armlaws.hw``; the
emulators are ``armlaws.emu``.
"""
