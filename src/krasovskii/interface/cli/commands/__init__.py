"""One module per command: ``register(subparsers)`` adds its parser, ``run(args)`` returns
``(payload, text)`` — the JSON object and the readable table."""

from . import (chart, dissipativity, montecarlo, reproduce, roots, simulate, stability, sweep,
               synthesize)

#: command name -> its module, in the order ``--help`` lists them
COMMANDS = {"stability": stability, "roots": roots, "sweep": sweep,
            "dissipativity": dissipativity, "synthesize": synthesize,
            "simulate": simulate, "reproduce": reproduce, "chart": chart,
            "montecarlo": montecarlo}
