from tifluid.app.launch import console

console()
