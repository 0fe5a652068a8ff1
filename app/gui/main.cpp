#include <QApplication>
#include <QLabel>

int main(int argc, char** argv) {
  QApplication app(argc, argv);
  QLabel label("palpation-workstation: skeleton");
  label.show();
  return app.exec();
}
