from tifluid.app.cli import console

console()
