"""One module per command: ``register(subparsers)`` adds its parser, ``run(args)`` returns
``(payload, text)`` — the JSON object and the readable table.  ``_common`` holds pieces of
text shared by several commands."""

from . import (certify, dissipativity, examples, l2gain, reproduce, roots, simulate, stability,
               sweep, synthesize)

#: command name -> its module, in the order ``--help`` lists them
COMMANDS = {"stability": stability, "roots": roots, "sweep": sweep,
            "dissipativity": dissipativity, "l2gain": l2gain, "synthesize": synthesize,
            "simulate": simulate, "reproduce": reproduce, "examples": examples,
            "certify": certify}
