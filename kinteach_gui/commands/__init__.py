"""``kinteach-cli`` subcommands, one module each; `kinteach_gui.cli` lists them."""
