"""One module per command: ``register(subparsers)`` adds its parser, ``run(args)`` returns
``(payload, text)`` — the JSON object and the readable table.  ``_common`` holds pieces of
text shared by several commands."""

from . import (certify, chart, dissipativity, estimate, examples, h2norm, l2gain, montecarlo,
               reproduce, roots, simulate, stability, sweep, synthesize)

#: command name -> its module, in the order ``--help`` lists them
COMMANDS = {"stability": stability, "roots": roots, "sweep": sweep, "certify": certify,
            "dissipativity": dissipativity, "l2gain": l2gain, "h2norm": h2norm,
            "synthesize": synthesize, "estimate": estimate, "simulate": simulate,
            "chart": chart, "montecarlo": montecarlo, "reproduce": reproduce,
            "examples": examples}
